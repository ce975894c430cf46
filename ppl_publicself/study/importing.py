"""Judgments saved by the page itself (a static host, or the page opened from the disk, saves a
CSV at the end) merged into a study database: ``publicself experiment import FILE.csv --db
study.sqlite --site SITE``.

Every row is checked as the server checks a trial (against the site's episodes and steps), the
whole file before anything is written; the rows go in as one transaction. Importing the same file
again stores nothing new (each trial is kept once); a row that contradicts a stored answer is
refused and nothing of the file is stored. Only the experiment's own rows are taken: a file whose
``source`` says anything but ``experiment`` (e.g. synthetic participants) is refused.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

from ..errors import InputError
from .stimuli import load_manifest, steps_by_episode
from .store import SOURCE, TrialError, TrialStore, validate_trials

__all__ = ["import_csv"]

_INTS = ("step", "order", "order_seed")
_FLOATS = ("p_apple", "rt_ms")
_TEXT = ("participant", "episode", "started_at", "answered_at")
_IGNORED = ("received_at", "source")  # set by the store / checked, not taken from the file


def _rows(path: Path) -> list[dict]:
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except OSError as e:
        raise InputError("judgments", str(path), f"cannot be read ({e.strerror})") from None
    except UnicodeDecodeError as e:
        raise InputError("judgments", str(path), f"not UTF-8 text (byte {e.start}); give the CSV the page saved") from None
    reader = csv.DictReader(io.StringIO(text))
    need = {"participant", "episode", "step", "p_apple", "rt_ms"}
    have = set(reader.fieldnames or [])
    if not need <= have:
        raise InputError("judgments", str(path), "lacks the columns " + ", ".join(sorted(need - have)) + "; give the "
                         "CSV the experiment page saved (participant, episode, step, p_apple, rt_ms, ...)")
    unknown = sorted(have - set(_INTS + _FLOATS + _TEXT + _IGNORED))
    if unknown:
        raise InputError("judgments", str(path), f"has a column {unknown[0]!r} the page does not write; give the CSV "
                         "the experiment page saved")
    out = []
    for i, row in enumerate(reader):
        line = i + 2
        if None in row:
            raise InputError(f"line {line}", str(path), "more fields than the header; the file is damaged")
        src = (row.get("source") or "").strip()
        if src not in ("", SOURCE):
            raise InputError(f"line {line}: source", src, f"only the experiment's own judgments (source = {SOURCE}) go "
                             "into a study database", source=str(path))
        t: dict = {}
        for k in _TEXT:
            v = row.get(k)
            if v not in (None, ""):
                t[k] = v
        for k in _INTS:
            v = (row.get(k) or "").strip()
            if v:
                if not v.lstrip("-").isdigit() or len(v) > 20:
                    raise InputError(f"line {line}: {k}", v, "a whole number", source=str(path))
                t[k] = int(v)
        for k in _FLOATS:
            v = (row.get(k) or "").strip()
            try:
                f = float(v)
            except ValueError:
                raise InputError(f"line {line}: {k}", v, "a number", source=str(path)) from None
            if not math.isfinite(f):
                raise InputError(f"line {line}: {k}", v, "a finite number", source=str(path))
            t[k] = f
        out.append(t)
    if not out:
        raise InputError("judgments", str(path), "holds no judgments (a header only)")
    return out


def import_csv(path: str | Path, db: str | Path, site: str | Path) -> dict:
    """Merge the page-saved judgments CSV ``path`` into database ``db`` (checked against the
    episodes of ``site``); ``{"stored": new rows, "repeats": rows already there}``."""
    path = Path(path)
    episodes, practice = steps_by_episode(load_manifest(site, "--site"))
    rows = _rows(path)
    try:
        trials = validate_trials(rows, episodes, practice)
        with TrialStore(db) as store:
            return store.add(trials)
    except TrialError as e:
        where = e.field
        if where.startswith("[") and "]" in where:  # [i].field -> the CSV line
            k = int(where[1:where.index("]")])
            where = f"line {k + 2}" + where[where.index("]") + 1:].replace(".", ": ", 1)
        raise InputError(where, e.value, f"{e.hint}; nothing of the file was stored", source=str(path)) from None
