"""A bounded HTTP client for the human-study tests: 127.0.0.1 only, every request with a timeout."""

from __future__ import annotations

import http.client
import json

TIMEOUT_S = 10.0  # every request of these tests


def _ids() -> dict:
    from ppl_publicself.study.stimuli import shipped_key

    return {name: i for i, name in shipped_key().items()}


#: the opaque id each shipped episode has in a built site (frames, manifest, trials)
ID = _ids()


def request(port: int, method: str, path: str, body: bytes | str | None = None, headers: dict | None = None):
    """``(status, JSON answer or None)`` of one request to 127.0.0.1:``port``."""
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=TIMEOUT_S)
    try:
        data = body.encode() if isinstance(body, str) else body
        conn.request(method, path, body=data, headers=headers or {})
        r = conn.getresponse()
        raw = r.read()
        try:
            return r.status, json.loads(raw)
        except ValueError:
            return r.status, None
    finally:
        conn.close()


def post(port: int, obj) -> tuple[int, dict | None]:
    """POST ``obj`` as JSON to /api/trials."""
    return request(port, "POST", "/api/trials", json.dumps(obj), {"Content-Type": "application/json"})


def trial(participant="p1", episode=ID["simple_pi_a"], step=0, p_apple=0.5, rt_ms=1234.0, **extra) -> dict:
    return {"participant": participant, "episode": episode, "step": step, "p_apple": p_apple, "rt_ms": rt_ms, **extra}
