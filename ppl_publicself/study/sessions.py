"""A participant's session, beside the trials: consent, the comprehension check, the end
questions, the recruitment platform's ids, completion.

The page posts one **event** per stage to ``POST /api/session`` (``{"participant", "event",
"data"}``); the store keeps one row per (participant, event) in the ``sessions`` table, and a
repeat with the same data is idempotent (a reload may send it again). Events:

* ``consent``: ``{"agreed": true, "study_id", "session_id", "prolific_pid", "user_agent",
  "screen": [w, h]}`` (the ids are null off Prolific);
* ``declined``: the participant did not consent (nothing else is recorded);
* ``comprehension``: ``{"passed": bool, "failures": n}``;
* ``catch``: ``{"passed": k, "of": n}``, the attention checks passed;
* ``questions``: the answers to the configured end questions;
* ``complete``: ``{"answered": n, "blurred": n}`` (times the page lost focus during trials).

``GET /api/progress?participant=ID`` answers what the store holds for a participant (its trials'
``[episode, step]`` and its events), which a reloaded page uses to resume where it was.
:func:`export_sessions` writes the events as a long CSV (one row per data field).
"""

from __future__ import annotations

import csv
import io
import json
import math
import secrets
from pathlib import Path
from typing import Any

from .store import FIELDS, TrialError, TrialStore, _now, _short

__all__ = ["EVENTS", "validate_event", "add_event", "progress", "export_sessions", "session_rows"]

EVENTS = ("consent", "declined", "comprehension", "catch", "questions", "complete")
MAX_KEYS = 50
MAX_VALUE = 2000


def _value_ok(v: Any) -> bool:
    if v is None or isinstance(v, bool):
        return True
    if isinstance(v, (int, float)):
        return math.isfinite(v) and abs(v) < 1e15
    if isinstance(v, str):
        return len(v) <= MAX_VALUE and "\x00" not in v
    if isinstance(v, list):
        return len(v) <= 10 and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                                    for x in v)
    return False


def validate_event(body: Any) -> dict:
    """A session event checked: ``{"participant", "event", "data"}`` with a participant id as a
    trial's, an event of :data:`EVENTS` and ``data`` an object of at most 50 plain values (text
    up to 2,000 characters, finite numbers, booleans, null, short lists of numbers)."""
    if not isinstance(body, dict) or set(body) != {"participant", "event", "data"}:
        raise TrialError("session", _short(body), "an object with exactly participant, event and data")
    p = body["participant"]
    if not isinstance(p, str) or not 1 <= len(p) <= 128 or not p.isprintable() or p != p.strip():
        raise TrialError("participant", _short(p), FIELDS["participant"][1])
    if body["event"] not in EVENTS:
        raise TrialError("event", _short(body["event"]), "one of " + ", ".join(EVENTS))
    data = body["data"]
    if not isinstance(data, dict) or len(data) > MAX_KEYS:
        raise TrialError("data", _short(data), f"an object of at most {MAX_KEYS} fields")
    for k, v in data.items():
        if not isinstance(k, str) or not 1 <= len(k) <= 64 or not k.isprintable():
            raise TrialError("data", _short(k), "field names of 1 to 64 printable characters")
        if not _value_ok(v):
            raise TrialError(f"data.{k}", _short(v), "text of at most 2,000 characters, a finite number, true, "
                             "false, null or a list of at most 10 numbers")
    return {"participant": p, "event": body["event"], "data": data}


def add_event(store: TrialStore, ev: dict) -> dict:
    """Store a validated event (one transaction). A repeat with the same data is idempotent; one
    with other data is refused (409) and the first kept. A first ``consent`` opens the
    participant's session: the answer carries its ``token`` (once), which every later write for
    that participant must send (:func:`check_token`)."""
    text = json.dumps(ev["data"], sort_keys=True, allow_nan=False)
    token = None
    with store._lock:
        cur = store._db.cursor()
        cur.execute("BEGIN IMMEDIATE")
        try:
            row = cur.execute("SELECT data FROM sessions WHERE participant = ? AND event = ?",
                              (ev["participant"], ev["event"])).fetchone()
            if row is not None and row[0] != text:
                raise TrialError("event", f"{ev['participant']}/{ev['event']}", "already recorded with other data; "
                                 "the first is kept", status=409)
            if row is None:
                cur.execute("INSERT INTO sessions (participant, event, data, received_at) VALUES (?, ?, ?, ?)",
                            (ev["participant"], ev["event"], text, _now()))
                if ev["event"] == "consent":
                    token = secrets.token_urlsafe(18)
                    cur.execute("INSERT OR IGNORE INTO sessions (participant, event, data, received_at) "
                                "VALUES (?, ?, ?, ?)", (ev["participant"], TOKEN_EVENT, json.dumps({"token": token}),
                                                        _now()))
            cur.execute("COMMIT")
        except BaseException:
            cur.execute("ROLLBACK")
            raise
    out = {"stored": int(row is None), "repeats": int(row is not None)}
    if token is not None:
        out["token"] = token
    return out


#: the internal event that holds a participant's session token (never posted, exported or told)
TOKEN_EVENT = "_token"


def check_token(store: TrialStore, participants, token: str | None) -> None:
    """Refuse (403) a write for a participant whose session holds a token, unless ``token`` is it.
    Participants without a session token (no consent through the page) need none."""
    for p in sorted(set(participants)):
        with store._lock:
            row = store._db.execute("SELECT data FROM sessions WHERE participant = ? AND event = ?",
                                    (p, TOKEN_EVENT)).fetchone()
        if row is not None and not secrets.compare_digest(json.loads(row[0])["token"], token or ""):
            raise TrialError("X-Session-Token", "(missing)" if not token else "(another)",
                             f"participant {_short(p)!r} has an open session; its writes come with its session token "
                             "(the page that consented holds it); nothing was stored", status=403)


def progress(store: TrialStore, participant: str) -> dict:
    """What the store holds for ``participant``: ``{"trials": [[episode, step], ...], "practice":
    [...], "events": {event: data}, "order_seed": the seed its trials carry (or null)}``."""
    with store._lock:
        db = store._db
        trials = db.execute("SELECT episode, step FROM trials WHERE participant = ? ORDER BY id",
                            (participant,)).fetchall()
        practice = db.execute("SELECT episode, step FROM practice_trials WHERE participant = ? ORDER BY id",
                              (participant,)).fetchall()
        events = db.execute("SELECT event, data FROM sessions WHERE participant = ? ORDER BY id",
                            (participant,)).fetchall()
        seed = db.execute("SELECT order_seed FROM trials WHERE participant = ? AND order_seed IS NOT NULL ORDER BY id "
                          "LIMIT 1", (participant,)).fetchone()
    return {"trials": [list(r) for r in trials], "practice": [list(r) for r in practice],
            "events": {e: json.loads(d) for e, d in events if e != TOKEN_EVENT},
            "session_open": any(e == TOKEN_EVENT for e, _ in events), "order_seed": seed[0] if seed else None}


SESSION_COLUMNS = ("participant", "event", "field", "value", "received_at")


def session_rows(store: TrialStore) -> list[dict]:
    """Every stored event as long rows of :data:`SESSION_COLUMNS` (one per data field)."""
    import sqlite3

    from ..errors import InputError

    with store._lock:
        try:
            found = store._db.execute("SELECT participant, event, data, received_at FROM sessions WHERE event != ? "
                                      "ORDER BY participant, id", (TOKEN_EVENT,)).fetchall()
        except sqlite3.DatabaseError as e:
            raise InputError("--db", str(store.path), f"it has no sessions table ({e}); a database written by an "
                             "earlier version holds trials only") from None
    out = []
    for p, ev, data, at in found:
        fields = json.loads(data) or {"": None}
        for k, v in fields.items():
            out.append({"participant": p, "event": ev, "field": k,
                        "value": json.dumps(v) if isinstance(v, list) else v, "received_at": at})
    return out


def export_sessions(db: str | Path, out: str | Path) -> int:
    """Write the sessions of database ``db`` as a long CSV at ``out``; the number of rows."""
    from ..output import check_writable, write_text

    check_writable(out, "--out")
    with TrialStore(db, readonly=True) as store:
        rows = session_rows(store)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(SESSION_COLUMNS)
    for r in rows:
        w.writerow(["" if r[c] is None else (str(r[c]).lower() if isinstance(r[c], bool) else r[c])
                    for c in SESSION_COLUMNS])
    write_text(out, buf.getvalue(), "--out")
    return len(rows)
