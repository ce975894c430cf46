"""A seeded fuzz of the live lab server with raw requests: bad request lines, headers and bodies,
requests from other sites, paths outside the site, and slow or stalled senders.

Every request goes over a raw socket to a server on 127.0.0.1 (bounded by client timeouts). What
must hold: every request gets an HTTP answer or a closed connection, never a server-side
traceback; nothing but well-formed trials without a foreign origin is ever stored (the database
holds exactly the trials that were acknowledged: a mutated trial may still be a valid one); stalled senders are dropped after the
server's request timeout, so they hold no thread; and ``/api/health`` still answers at the end.
"""

from __future__ import annotations

import json
import random
import socket
import threading
import time

import pytest
from _lab import ID, request, trial

from ppl_publicself.study import LabServer

TIMEOUT = 1.0  # the server's request timeout in these tests (the default is 30 s)
EPISODES = sorted(ID.values())


@pytest.fixture
def lab_fast(site, tmp_path):
    with LabServer(site, tmp_path / "study.sqlite", port=0, request_timeout=TIMEOUT).start() as server:
        yield server


def _send(port: int, raw: bytes, *, close_write: bool = True, wait: float = 10.0) -> bytes:
    """Send ``raw`` on a new connection and read the answer until the server closes it."""
    with socket.create_connection(("127.0.0.1", port), timeout=wait) as s:
        try:
            s.sendall(raw)
            if close_write:
                s.shutdown(socket.SHUT_WR)
        except (BrokenPipeError, ConnectionResetError):
            pass  # the server answered and closed before taking it all
        return _read_to_close(s)


def _read_to_close(s: socket.socket) -> bytes:
    """Everything the server sends on ``s`` until it closes the connection (or resets it)."""
    out = b""
    try:
        while chunk := s.recv(65536):
            out += chunk
    except ConnectionResetError:
        pass
    return out


def _status(answer: bytes) -> int | None:
    """The status of the first answer on a connection (``None``: closed without one); an
    HTTP/0.9-style request line gets the error page without a status line."""
    line = answer.split(b"\r\n", 1)[0]
    if line.startswith(b"HTTP/1.") and len(line) >= 12 and line[9:12].isdigit():
        return int(line[9:12])
    if b"Error code: " in answer:
        return int(answer.split(b"Error code: ", 1)[1][:3])
    return None


def _post(path: bytes, body: bytes, headers: list[bytes] | None = None, host: bytes = b"127.0.0.1") -> bytes:
    head = [b"POST " + path + b" HTTP/1.1", b"Host: " + host]
    head += headers if headers is not None else [b"Content-Type: application/json",
                                                 b"Content-Length: " + str(len(body)).encode()]
    return b"\r\n".join(head) + b"\r\n\r\n" + body


def _mutated_trial(rng: random.Random) -> object:
    """A trial with one or two fields broken (or the whole body of a wrong shape)."""
    t = trial(participant=f"fz{rng.randrange(1000)}", episode=rng.choice(EPISODES), step=rng.randrange(3),
              p_apple=round(rng.random(), 3))
    bad_values = [None, "", " ", "x" * 5000, -1, 1e308, -1e308, 2 ** 70, True, [], {}, [1, 2], {"a": 1}, "NaN",
                  0.5, "2026-13-45", "\x00", "\ud800"[:0] + "\u202e", 11, 1.5]
    for _ in range(rng.choice((1, 2))):
        key = rng.choice(list(t) + ["extra_field", "order", "started_at"])
        t[key] = rng.choice(bad_values)
    shape = rng.randrange(6)
    if shape == 0:
        return [t] * rng.randrange(0, 4)
    if shape == 1:
        return {"trials": [t]}
    return t


def _cases(rng: random.Random) -> list[tuple[str, bytes]]:
    """(category, raw request) pairs: bad or hostile requests (a mutated body may still be a valid trial)."""
    out: list[tuple[str, bytes]] = []
    methods = [b"GET", b"POST", b"PUT", b"DELETE", b"PATCH", b"HEAD", b"OPTIONS", b"TRACE", b"CONNECT", b"G E T",
               b"get", b"\x00GET", b"BREW"]
    paths = [b"/", b"/api/health", b"/api/trials", b"/api/nothing", b"/frames/", b"/vendor/", b"/../etc/passwd",
             b"/%2e%2e/%2e%2e/etc/passwd", b"/%00", b"/" + b"a" * 5000, b"/index.html?x=%ff%fe", b"*",
             b"http://evil.example/", b"/api/trials/../health", b"//etc/passwd", b"/%", b"/\xff\xfe", b""]
    versions = [b"HTTP/1.1", b"HTTP/1.0", b"HTTP/2.0", b"HTTP/0.9", b"", b"HTTP/1.1 extra", b"HTTP/x", b"FTP/1.0"]
    for _ in range(70):  # request lines
        line = b" ".join(x for x in (rng.choice(methods), rng.choice(paths), rng.choice(versions)) if x)
        out.append(("request line", line + b"\r\nHost: 127.0.0.1\r\n\r\n"))
    for _ in range(10):  # raw garbage
        out.append(("garbage", bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300))) + b"\r\n\r\n"))
    body = json.dumps(trial(participant="hdr")).encode()
    header_sets = [
        [b"Content-Length: -1"], [b"Content-Length: abc"], [b"Content-Length: 1e3"],
        [b"Content-Length: 99999999999999999999"], [b"Content-Length: "], [b"Transfer-Encoding: chunked"],
        [b"Content-Length: 5", b"Content-Length: 500"], [b"Content-Length: 0x10"], [b"Content-Length"],
        [b"Content-Length: " + str(len(body)).encode(), b"Origin: http://evil.example"],
        [b"Content-Length: " + str(len(body)).encode(), b"Origin: null"],
        [b"Content-Length: " + str(len(body)).encode(), b"Origin: http://127.0.0.1.evil.example"],
        [b"Content-Length: " + str(len(body)).encode(), b"Content-Type: text/plain", b"Origin: https://evil.example"],
        [b"Content-Length: " + str(len(body) + 50).encode()], [b"Content-Length: 2"],
        [b"X-Long: " + b"v" * 70_000, b"Content-Length: " + str(len(body)).encode()],
        [b"Bad header without a colon", b"Content-Length: " + str(len(body)).encode()],
        [b"X: y"] * 150 + [b"Content-Length: " + str(len(body)).encode()],
        [b"Content-Length: \x00" + str(len(body)).encode()],
        [b"Content-Length: 2000000"],
    ]
    for i in range(40):  # headers (the body is a good trial: only the headers are wrong)
        hs = header_sets[i % len(header_sets)]
        out.append(("headers", _post(b"/api/trials", body, hs)))
    for _ in range(50):  # bodies
        kind = rng.randrange(5)
        if kind == 0:
            raw = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 500)))
        elif kind == 1:
            txt = json.dumps(trial(participant="cut"))
            raw = txt[: rng.randrange(1, len(txt))].encode()
        elif kind == 2:
            n = rng.choice((10, 1000, 100_000))
            raw = (b"[" * n + b"]" * n) if rng.random() < 0.5 else (b'{"a":' * n + b"1" + b"}" * n)
        elif kind == 3:
            raw = json.dumps(trial(participant="nan")).replace('"p_apple": 0.5', '"p_apple": NaN').encode()
        else:
            raw = json.dumps(_mutated_trial(rng)).encode()
        out.append(("body", _post(b"/api/trials", raw)))
    for _ in range(10):  # a good trial from another site, in every way a browser could send it
        origin = rng.choice([b"http://evil.example", b"null", b"file://", b"http://127.0.0.1:1", b"javascript:x"])
        raw = json.dumps(trial(participant="evil")).encode()
        out.append(("origin", _post(b"/api/trials", raw, [b"Content-Type: text/plain", b"Origin: " + origin,
                                                          b"Content-Length: " + str(len(raw)).encode()])))
    return out


def _stalled(rng: random.Random) -> list[bytes]:
    """Senders that stop before the request is complete and keep the connection open."""
    good = json.dumps(trial(participant="slow")).encode()
    out = [b"GET /index.ht", b"POST /api/trials HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Le",
           _post(b"/api/trials", good[:10], [b"Content-Length: 100"]),
           _post(b"/api/trials", b"", [b"Content-Length: 100"]), b"", b"GET / HTTP/1.1\r\n"]
    return [rng.choice(out) for _ in range(20)]


def test_two_hundred_hostile_raw_requests_leave_no_traceback_and_no_stored_trial(lab_fast, capfd):
    rng = random.Random(24)
    cases = _cases(rng)
    assert len(cases) >= 180
    port = lab_fast.port
    answers: dict[str, list] = {}
    acknowledged = 0
    for cat, raw in cases:
        answer = _send(port, raw)
        answers.setdefault(cat, []).append(_status(answer))
        if _status(answer) == 200 and cat == "body":
            acknowledged += json.loads(answer.split(b"\r\n\r\n", 1)[1])["stored"]
    # stalled senders, all at once: each is dropped after the request timeout (no thread held)
    stalled = _stalled(rng)
    threads_before = threading.active_count()
    socks = []
    for raw in stalled:
        s = socket.create_connection(("127.0.0.1", port), timeout=10)
        if raw:
            s.sendall(raw)
        socks.append(s)
    time.sleep(0.3)
    assert threading.active_count() >= threads_before + len(stalled) // 2  # the server is holding them now
    t0 = time.monotonic()
    closed = []
    for s in socks:
        with s:
            data = _read_to_close(s)
            closed.append((time.monotonic() - t0, _status(data)))
    assert all(dt < TIMEOUT + 5.0 for dt, _ in closed), closed
    deadline = time.monotonic() + 5.0
    while threading.active_count() > threads_before and time.monotonic() < deadline:
        time.sleep(0.05)
    assert threading.active_count() <= threads_before, "stalled connections still hold handler threads"
    n_requests = len(cases) + len(stalled)
    assert n_requests >= 200

    # every request got an answer (or, for garbage and stalls, a closed connection); a success only
    # for a page of the site or a body that is a valid trial after all
    ok = {"request line": (200, 301), "body": (200,)}
    for cat, sts in answers.items():
        assert all(s is None or 400 <= s < 600 or s in ok.get(cat, ()) for s in sts), (cat, sts)
    assert all(s is not None for s in answers["headers"] + answers["body"] + answers["origin"])
    assert all(s == 403 for s in answers["origin"]), answers["origin"]
    assert sum(s == 200 for s in answers["body"]) < len(answers["body"]) // 5  # the bodies are mostly bad
    assert lab_fast.store.count() == acknowledged, lab_fast.store.rows()
    assert not any(r["participant"] in ("evil", "hdr", "slow", "cut", "nan") for r in lab_fast.store.rows())
    status, health = request(port, "GET", "/api/health")
    assert status == 200 and health["ok"] is True and health["n_trials"] == acknowledged
    # the server still stores a good trial from its own page
    good = json.dumps(trial(participant="ok")).encode()
    assert _status(_send(port, _post(b"/api/trials", good, [b"Content-Type: application/json",
                                                            f"Origin: http://127.0.0.1:{port}".encode(),
                                                            b"Content-Length: " + str(len(good)).encode()],
                                     host=f"127.0.0.1:{port}".encode()))) == 200
    assert lab_fast.store.count() == acknowledged + 1
    err = capfd.readouterr().err
    assert "Traceback" not in err and "Exception" not in err, err[-3000:]


def test_no_directory_listing_and_no_file_outside_the_site(site, tmp_path):
    import shutil

    copy = tmp_path / "site"
    shutil.copytree(site, copy, symlinks=True)
    secret = tmp_path / "secret.txt"
    secret.write_text("not for participants")
    (copy / "frames" / "link.txt").symlink_to(secret)
    (copy / "frames" / "inside.json").symlink_to(copy / "manifest.json")
    with LabServer(copy, tmp_path / "db.sqlite", port=0, request_timeout=TIMEOUT).start() as lab:
        for path in ("/frames/", "/vendor/", "/frames", "/frames/link.txt", "/frames/%2e%2e/%2e%2e/secret.txt"):
            answer = _send(lab.port, b"GET " + path.encode() + b" HTTP/1.1\r\nHost: x\r\n\r\n")
            assert _status(answer) in (301, 404), (path, answer[:200])
            assert b"not for participants" not in answer and b"Directory listing" not in answer
        assert request(lab.port, "GET", "/frames/inside.json")[0] == 200  # a link within the site is served
        assert request(lab.port, "GET", "/index.html")[0] == 200
