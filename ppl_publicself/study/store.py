"""The study's database: participants' judgments, one row per (participant, episode, step t).

A judgment is a participant's answer at one frame of the experiment (section 5.1, figure 6):
after action ``t`` of an episode, how likely the robot wants an apple, read from a 0 to 100
slider and stored as ``p_apple = slider / 100`` in [0, 1], next to the model's posterior row
``t`` (see :mod:`ppl_publicself.study.stimuli` for the alignment).

:class:`TrialStore` keeps them in SQLite:

* **Durable on acknowledgement.** Each call of :meth:`TrialStore.add` is one transaction,
  committed (WAL journal, ``synchronous=FULL``) before it returns; the server answers 200 only
  after that, so a crash, ``SIGKILL`` included, loses nothing that was acknowledged.
* **Once per trial.** ``UNIQUE (participant, episode, step)``: the same trial sent again is
  stored once (an idempotent repeat); a repeat with a different answer is refused
  (:class:`TrialError`, 409) and the first answer kept.
* **Checked first, all or nothing.** :func:`validate_trials` checks a whole request (types,
  ranges, known episode and step, unknown fields) before anything is written; a list with one
  bad trial stores none of them.
* **Practice apart.** Trials sent with ``practice: true`` go to their own table and are never
  exported as data.

:func:`export_csv` writes the tidy long table ``participant, episode, step, p_apple, rt_ms,
order, order_seed, started_at, answered_at, received_at`` that ``publicself compare`` reads.
"""

from __future__ import annotations

import csv
import errno
import io
import math
import sqlite3
import threading
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Mapping

from ..errors import InputError

__all__ = ["TrialStore", "TrialError", "validate_trials", "export_csv", "CSV_COLUMNS", "FIELDS"]

#: the columns of the exported CSV, in order (``compare`` needs the first four)
CSV_COLUMNS = ("participant", "episode", "step", "p_apple", "rt_ms", "order", "order_seed",
               "started_at", "answered_at", "received_at", "source")
#: the ``source`` of every exported row: it came through the experiment (``compare`` says so)
SOURCE = "experiment"
#: the fields a trial may carry: name -> (required, what it is)
FIELDS = {
    "participant": (True, "the participant's id: text of 1 to 128 printable characters, not starting or "
                          "ending with a space"),
    "episode": (True, "the name of an episode in the site's manifest"),
    "step": (True, "a whole number t from 0 to the episode's number of actions - 1"),
    "p_apple": (True, "the answer as a probability: a number from 0 to 1 (slider / 100)"),
    "rt_ms": (True, "the reaction time in milliseconds: a number from 0 to 86,400,000"),
    "order": (False, "the episode's position in the participant's order (1 = first): a whole number from 1 to 10,000"),
    "order_seed": (False, "the seed the participant's episode order was drawn from: a whole number from 0 to 2**32 - 1"),
    "started_at": (False, "when the frame appeared, as the browser's ISO 8601 time with its zone, e.g. "
                          "2026-01-01T10:00:00.000Z (at most 40 characters)"),
    "answered_at": (False, "when the answer was given, as the browser's ISO 8601 time with its zone, e.g. "
                           "2026-01-01T10:00:01.234Z (at most 40 characters)"),
    "practice": (False, "true for a practice trial (kept apart, never exported), else false"),
}
MAX_TRIALS_PER_REQUEST = 5000
MAX_RT_MS = 86_400_000

_SCHEMA = """
CREATE TABLE IF NOT EXISTS {table} (
    id INTEGER PRIMARY KEY,
    participant TEXT NOT NULL,
    episode TEXT NOT NULL,
    step INTEGER NOT NULL,
    p_apple REAL NOT NULL CHECK (p_apple >= 0 AND p_apple <= 1),
    rt_ms REAL NOT NULL CHECK (rt_ms >= 0),
    "order" INTEGER,
    order_seed INTEGER,
    started_at TEXT,
    answered_at TEXT,
    received_at TEXT NOT NULL,
    UNIQUE (participant, episode, step)
)"""
#: what the page records about a participant's session (consent, comprehension, questions, the
#: platform's ids, completion), one row per (participant, event): see :mod:`.sessions`
_SESSIONS_SCHEMA = """
CREATE TABLE IF NOT EXISTS sessions (
    id INTEGER PRIMARY KEY,
    participant TEXT NOT NULL,
    event TEXT NOT NULL,
    data TEXT NOT NULL,
    received_at TEXT NOT NULL,
    UNIQUE (participant, event)
)"""
_COLS = ("participant", "episode", "step", "p_apple", "rt_ms", "order", "order_seed", "started_at", "answered_at",
         "received_at")


class TrialError(InputError):
    """A trial (or a request of trials) the store refuses; ``status`` is the HTTP status to answer."""

    def __init__(self, field: str, value: Any, hint: str, *, status: int = 400):
        super().__init__(field, value, hint)
        self.status = status


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _short(v: Any) -> Any:
    """A value fit to quote in a message (long text cut)."""
    if isinstance(v, str) and len(v) > 60:
        return v[:57] + "..."
    if isinstance(v, (list, dict)):
        text = repr(v)
        return text if len(text) <= 60 else text[:57] + "..."
    return v


def _text(where: str, name: str, v: Any, lo: int, hi: int) -> str:
    if not isinstance(v, str):
        raise TrialError(f"{where}{name}", _short(v), f"expected text; {FIELDS[name][1]}")
    if not lo <= len(v) <= hi or not v.isprintable():
        raise TrialError(f"{where}{name}", _short(v), FIELDS[name][1])
    return v


def _check_one(t: Any, where: str, episodes: Mapping[str, int], practice: Mapping[str, int]) -> dict:
    if not isinstance(t, dict):
        raise TrialError(where.rstrip(".") or "trial", _short(t), "each trial is a JSON object with the fields "
                         + ", ".join(k for k, (req, _) in FIELDS.items() if req))
    unknown = sorted(set(t) - set(FIELDS))
    if unknown:
        raise TrialError(f"{where}{unknown[0]}", _short(t[unknown[0]]), "not a field of a trial; the fields are "
                         + ", ".join(FIELDS))
    for k, (req, what) in FIELDS.items():
        if req and k not in t:
            raise TrialError(f"{where}{k}", None, f"missing; {what}")
    is_practice = t.get("practice", False)
    if not isinstance(is_practice, bool):
        raise TrialError(f"{where}practice", _short(is_practice), FIELDS["practice"][1])
    participant = _text(where, "participant", t["participant"], 1, 128)
    if participant != participant.strip():
        raise TrialError(f"{where}participant", _short(participant), FIELDS["participant"][1])
    known = practice if is_practice else episodes
    ep = t["episode"]
    if not isinstance(ep, str):
        raise TrialError(f"{where}episode", _short(ep), f"expected text; {FIELDS['episode'][1]}")
    if ep not in known:
        what = "practice episode" if is_practice else "episode"
        raise TrialError(f"{where}episode", _short(ep), f"not a {what} of this experiment; use one of "
                         + ", ".join(sorted(known)))
    step = t["step"]
    if not _is_int(step):
        raise TrialError(f"{where}step", _short(step), f"expected a whole number; {FIELDS['step'][1]}")
    if not 0 <= step < known[ep]:
        raise TrialError(f"{where}step", step, f"episode {ep!r} has steps 0 to {known[ep] - 1}")
    p = t["p_apple"]
    if not _is_num(p):
        raise TrialError(f"{where}p_apple", _short(p), f"expected a finite number; {FIELDS['p_apple'][1]}")
    if not 0 <= p <= 1:
        raise TrialError(f"{where}p_apple", p, FIELDS["p_apple"][1] + "; send the slider's 0 to 100 divided by 100")
    rt = t["rt_ms"]
    if not _is_num(rt) or not 0 <= rt <= MAX_RT_MS:
        raise TrialError(f"{where}rt_ms", _short(rt), FIELDS["rt_ms"][1])
    out = {"participant": participant, "episode": ep, "step": int(step), "p_apple": float(p), "rt_ms": float(rt),
           "practice": is_practice}
    for k, lo, hi in (("order", 1, 10_000), ("order_seed", 0, 2**32 - 1)):
        v = t.get(k)
        if v is not None and (not _is_int(v) or not lo <= v <= hi):
            raise TrialError(f"{where}{k}", _short(v), FIELDS[k][1])
        out[k] = v
    for k in ("started_at", "answered_at"):
        v = t.get(k)
        out[k] = None if v is None else _timestamp(where, k, _text(where, k, v, 1, 40))
    return out


def _timestamp(where: str, name: str, v: str) -> str:
    """``v`` if it is an ISO 8601 date and time with a time zone (what ``Date.toISOString`` gives)."""
    try:
        when = datetime.fromisoformat(v)
    except ValueError:
        when = None
    if when is None or when.tzinfo is None or "T" not in v:
        raise TrialError(f"{where}{name}", _short(v), FIELDS[name][1])
    return v


def validate_trials(body: Any, episodes: Mapping[str, int], practice: Mapping[str, int] | None = None) -> list[dict]:
    """Check a request's JSON (one trial object or a list of them) against the site's episodes
    (``{name: number of steps}``) and practice episodes; the normalised trials, or a
    :class:`TrialError` naming the first bad field (``[i].field`` in a list), its value and the fix."""
    practice = practice or {}
    if isinstance(body, list):
        if not body:
            raise TrialError("trials", [], "an empty list; send one trial object or a list of them")
        if len(body) > MAX_TRIALS_PER_REQUEST:
            raise TrialError("trials", f"{len(body)} trials", f"at most {MAX_TRIALS_PER_REQUEST:,} trials per request",
                             status=413)
        trials = [_check_one(t, f"[{i}].", episodes, practice) for i, t in enumerate(body)]
    else:
        trials = [_check_one(body, "", episodes, practice)]
    keys = [(t["practice"], t["participant"], t["episode"], t["step"]) for t in trials]
    if len(set(keys)) != len(keys):
        seen = set()
        for i, k in enumerate(keys):
            if k in seen:
                raise TrialError(f"[{i}]", f"{k[1]}/{k[2]}/{k[3]}", "the same (participant, episode, step) twice in "
                                 "one request; send each trial once")
            seen.add(k)
    return trials


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds")


#: SQLite's result codes that are faults of the system, with the errno they stand for: SQLITE_FULL,
#: SQLITE_IOERR, SQLITE_CANTOPEN, SQLITE_NOMEM, SQLITE_BUSY, SQLITE_LOCKED, SQLITE_READONLY
_FAULTS = {13: errno.ENOSPC, 10: errno.EIO, 14: errno.EIO, 7: errno.ENOMEM, 5: errno.EBUSY, 6: errno.EBUSY,
           8: errno.EROFS}


def _fault(e: sqlite3.Error) -> int | None:
    """The errno of a SQLite failure that is the system's (see :data:`_FAULTS`), else ``None``."""
    code = getattr(e, "sqlite_errorcode", None)
    if code is not None:
        return _FAULTS.get(code & 0xFF)
    text = str(e).lower()
    if "disk is full" in text:
        return errno.ENOSPC
    return errno.EIO if ("disk i/o error" in text or "unable to open" in text) else None


class TrialStore:
    """The SQLite file of a study's judgments (see the module docstring); safe to share between
    the threads of one server (one connection, one lock)."""

    def __init__(self, path: str | Path, *, readonly: bool = False, field: str = "--db"):
        self.path = Path(path)
        self._lock = threading.Lock()
        try:
            if readonly:
                if not self.path.is_file():
                    raise InputError(field, str(path), "no such database file; give the --db that "
                                     "`publicself experiment serve` wrote")
                self._db = sqlite3.connect(self.path.resolve().as_uri() + "?mode=ro", uri=True, check_same_thread=False)
            else:
                from ..output import check_writable

                check_writable(self.path, field)  # a regular file (or none yet) in a folder we may write to
                self.path.parent.mkdir(parents=True, exist_ok=True)
                self._db = sqlite3.connect(self.path, check_same_thread=False, isolation_level=None)
                self._db.execute("PRAGMA journal_mode=WAL")
                self._db.execute("PRAGMA synchronous=FULL")
                self._db.execute("PRAGMA busy_timeout=10000")
                for table in ("trials", "practice_trials"):
                    self._db.execute(_SCHEMA.format(table=table))
                self._db.execute(_SESSIONS_SCHEMA)
            self._db.execute("SELECT count(*) FROM trials").fetchone()
        except sqlite3.DatabaseError as e:
            fault = _fault(e)
            if fault is not None:  # the system failed (a full disk, an I/O error), not the user's file
                raise OSError(fault, f"the study database cannot be written ({e})", str(path)) from None
            raise InputError(field, str(path), f"not a study database ({e}); give a new file name or the "
                             "--db that `publicself experiment serve` wrote") from None
        except UnicodeDecodeError:  # a damaged schema: SQLite's own message is not text
            raise InputError(field, str(path), "not a study database (its schema is damaged); give a new file name "
                             "or the --db that `publicself experiment serve` wrote") from None

    def close(self) -> None:
        with self._lock:
            self._db.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def add(self, trials: list[dict]) -> dict:
        """Store validated trials (:func:`validate_trials`) in one transaction: all or none.

        Returns ``{"stored": new rows, "repeats": trials already stored with the same answer}``.
        A trial already stored with another answer raises :class:`TrialError` (409) and stores nothing."""
        received = _now()
        with self._lock:
            cur = self._db.cursor()
            cur.execute("BEGIN IMMEDIATE")
            try:
                stored = repeats = 0
                for i, t in enumerate(trials):
                    table = "practice_trials" if t["practice"] else "trials"
                    row = cur.execute(f"SELECT p_apple, rt_ms FROM {table} WHERE participant = ? AND episode = ? "
                                      "AND step = ?", (t["participant"], t["episode"], t["step"])).fetchone()
                    if row is not None:
                        if row == (t["p_apple"], t["rt_ms"]):
                            repeats += 1
                            continue
                        where = f"[{i}]" if len(trials) > 1 else "trial"
                        raise TrialError(where, f"{t['participant']}/{t['episode']}/{t['step']}",
                                         f"already stored with another answer (p_apple {row[0]}, rt_ms {row[1]}); "
                                         "the first answer is kept; a trial is answered once", status=409)
                    vals = {**t, "received_at": received}
                    cur.execute(f'INSERT INTO {table} (participant, episode, step, p_apple, rt_ms, "order", order_seed, '
                                "started_at, answered_at, received_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                                tuple(vals[c] for c in _COLS))
                    stored += 1
                cur.execute("COMMIT")
            except BaseException:
                cur.execute("ROLLBACK")
                raise
        return {"stored": stored, "repeats": repeats}

    def count(self, *, practice: bool = False) -> int:
        with self._lock:
            return self._db.execute(f"SELECT count(*) FROM {'practice_trials' if practice else 'trials'}").fetchone()[0]

    def rows(self, *, practice: bool = False) -> list[dict]:
        """Every stored trial as a dict of :data:`CSV_COLUMNS`, ordered by participant, order, episode, step."""
        table = "practice_trials" if practice else "trials"
        cols = ", ".join(f'"{c}"' for c in _COLS)
        with self._lock:
            try:
                cur = self._db.execute(f"SELECT {cols} FROM {table} ORDER BY participant, \"order\", episode, step")
                found = cur.fetchall()
            except sqlite3.DatabaseError as e:  # a foreign table of that name, or none
                raise InputError("--db", str(self.path), f"its table {table!r} is not a study table ({e}); give the "
                                 "--db that `publicself experiment serve` wrote") from None
            except UnicodeDecodeError:  # damaged text in a row
                raise InputError("--db", str(self.path), f"its table {table!r} holds text that is not UTF-8 (the file "
                                 "is damaged or was changed outside `publicself experiment serve`)") from None
        return [_checked_row(dict(zip(_COLS, r)), i, table, str(self.path)) for i, r in enumerate(found)]


def _checked_row(row: dict, i: int, table: str, source: str) -> dict:
    """A stored row, checked for what the export promises ``compare`` (a tampered database is refused)."""
    def bad(name, want):
        raise InputError(f"{table}[{i}].{name}", row[name], f"{want}; the database was changed outside "
                         "`publicself experiment serve`", source=source)

    for name in ("participant", "episode", "received_at"):
        if not isinstance(row[name], str) or not row[name]:
            bad(name, "non-empty text")
    if not _is_int(row["step"]) or row["step"] < 0:
        bad("step", "a whole number >= 0")
    if not _is_num(row["p_apple"]) or not 0 <= row["p_apple"] <= 1:
        bad("p_apple", "a probability from 0 to 1")
    if not _is_num(row["rt_ms"]) or not 0 <= row["rt_ms"] <= MAX_RT_MS:
        bad("rt_ms", f"a reaction time from 0 to {MAX_RT_MS:,} ms")
    for name in ("order", "order_seed"):
        if row[name] is not None and (not _is_int(row[name]) or row[name] < 0):
            bad(name, "a whole number >= 0, or empty")
    return row


def _csv_value(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return str(int(v)) if v.is_integer() else repr(v)
    return str(v)


def rows_to_csv(rows: list[dict]) -> str:
    """The tidy CSV text of :data:`CSV_COLUMNS` rows."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for r in rows:
        w.writerow([_csv_value(r.get(c, SOURCE if c == "source" else None)) for c in CSV_COLUMNS])
    return buf.getvalue()


def export_csv(db: str | Path, out: str | Path, *, practice: bool = False) -> int:
    """Write the judgments of database ``db`` as a tidy CSV at ``out`` (atomically); the number of
    rows. ``practice=True`` writes the practice trials instead (never mixed with the data). The
    shipped episodes' opaque ids (:func:`~ppl_publicself.study.stimuli.stimulus_id`) are written as
    their names; other episodes keep their ids (``compare --episodes FILE`` maps those)."""
    from ..output import check_writable, write_text

    from .stimuli import shipped_key

    check_writable(out, "--out")
    side = dictionary_path(out)
    check_writable(side, "--out")
    with TrialStore(db, readonly=True) as store:
        rows = store.rows(practice=practice)
    key = shipped_key()  # the shipped episodes' opaque ids, back to their names (others stay ids)
    rows = [{**r, "episode": key.get(r["episode"], r["episode"])} for r in rows]
    write_text(out, rows_to_csv(rows), "--out")
    from ..output import write_json

    write_json(side, data_dictionary(practice), "--out")
    return len(rows)


def dictionary_path(out: str | Path) -> Path:
    """Where the data dictionary of an export at ``out`` goes: ``NAME_dictionary.json`` beside it."""
    out = Path(out)
    return out.with_name(out.stem + "_dictionary.json")


#: what each exported column holds, beyond :data:`FIELDS`: (description, unit, min, max)
_COLUMN_INFO = {
    "participant": ("the participant's id (Prolific's PROLIFIC_PID, the URL's participant, or typed in)", None, None,
                    None),
    "episode": ("the episode's name (a shipped episode's), or the opaque id the site gave it (ep- and 12 hex "
                "digits of the episode file's SHA-256)", None, None, None),
    "step": ("t: the frame after the actor's action t, lined up with row t of the model's posterior", None, 0, None),
    "p_apple": ("the answer to 'How likely is it that the robot wants an apple?': the slider's 0-100 divided by 100",
                None, 0, 1),
    "rt_ms": ("milliseconds from the frame's appearance to Continue", "ms", 0, MAX_RT_MS),
    "order": ("the episode's position in the participant's order (1 = first)", None, 1, 10_000),
    "order_seed": ("the seed the participant's episode order was drawn from (mulberry32)", None, 0, 2**32 - 1),
    "started_at": ("when the frame appeared, the browser's clock (ISO 8601, UTC)", None, None, None),
    "answered_at": ("when Continue was pressed, the browser's clock (ISO 8601, UTC)", None, None, None),
    "received_at": ("when the server stored the answer, the server's clock (ISO 8601, UTC)", None, None, None),
    "source": (f"where the row comes from: {SOURCE} (recorded by the experiment; compare reads it)", None, None, None),
}


def data_dictionary(practice: bool = False) -> dict:
    """The export's data dictionary: a Psych-DS style description (schema.org ``Dataset`` with a
    ``PropertyValue`` per column of :data:`CSV_COLUMNS`)."""
    vars_ = []
    for c in CSV_COLUMNS:
        desc, unit, lo, hi = _COLUMN_INFO[c]
        v = {"@type": "PropertyValue", "name": c, "description": desc}
        if unit:
            v["unitText"] = unit
        if lo is not None:
            v["minValue"] = lo
        if hi is not None:
            v["maxValue"] = hi
        vars_.append(v)
    what = "practice trials (not data)" if practice else "judgments"
    return {"@context": "https://schema.org/", "@type": "Dataset",
            "name": f"PublicSelf observer study: {what}",
            "description": "One row per (participant, episode, step): a participant's answer at one frame of the "
                           "observer's view, written by `publicself experiment export` (ppl-publicself).",
            "variableMeasured": vars_}
