"""The study configuration: what an experimenter edits before running the study with people.

One JSON file (``publicself experiment build --config study.json``; :data:`DEFAULT_CONFIG`
without one) holds what an ethics board and a recruitment platform ask for, and what guards the
data's quality:

* ``title``, ``duration_minutes``: shown on the consent page;
* ``consent``: ``paragraphs`` of the information sheet, the ``agree`` and ``decline`` labels (a
  participant who declines sees ``declined`` and nothing is recorded but that);
* ``comprehension``: ``questions`` on the instructions (``prompt``, ``options``, the index of the
  right ``answer``), all to be answered right to go on; after a wrong try the instructions come
  again, at most ``attempts`` tries, then the study ends with ``failed`` (recorded);
* ``min_ms_per_frame``: "Continue" stays disabled this long on every frame (a speed guard);
* ``counterbalance_slider``: participants with an odd order seed see the slider reversed (0 =
  surely an apple); the stored ``p_apple`` is always P(apple), and the consent event records
  ``slider_reversed``;
* ``catch_trials``: that many attention checks ("move the slider all the way to 100") at the start
  of episodes chosen from the order seed (never the first); the ``catch`` event records how many
  were passed (answer at least 90);
* ``questions``: questions at the end (``name``, ``prompt``, ``options`` or none for free text,
  ``required``), e.g. demographics and feedback;
* ``debrief``: paragraphs shown at the end;
* ``completion``: where a finished participant goes: ``url`` (e.g. Prolific's completion link,
  https only) and/or a ``code`` to show.

All text is plain text (the page escapes it). :func:`load_config` checks every field and names
the first bad one, its value and what is allowed.
"""

from __future__ import annotations

import copy
import math
import re
from pathlib import Path
from typing import Any

from ..errors import InputError

__all__ = ["DEFAULT_CONFIG", "load_config", "check_config"]

DEFAULT_CONFIG: dict[str, Any] = {
    "title": "Watching a robot",
    "duration_minutes": 15,
    "consent": {
        "paragraphs": [
            "This is a study of how people judge what a robot wants. You will watch short episodes of a "
            "robot walking in a field with fruit and answer, at every frame, how likely it is that the robot "
            "wants an apple.",
            "Taking part is voluntary. You may stop at any time by closing the page. We record your answers, "
            "how long you take, and the identifiers of your recruitment platform; nothing else about you.",
            "(Replace this text with the information sheet your ethics board approved: `publicself experiment "
            "build --config study.json`.)",
        ],
        "agree": "I have read this and agree to take part",
        "decline": "I do not want to take part",
        "declined": "Thank you. You have not taken part, and nothing was recorded. You may close this page.",
    },
    "comprehension": {
        "attempts": 3,
        "questions": [
            {"prompt": "How many apples and pears are on the field?",
             "options": ["One of each", "Two apples and two pears", "It varies"], "answer": 1},
            {"prompt": "What does the robot want?",
             "options": ["Both fruits", "Either an apple or a pear, one of the two", "Nothing in particular"],
             "answer": 1},
            {"prompt": "Does the robot know where the fruits are at the start of an episode?",
             "options": ["Yes", "No"], "answer": 1},
        ],
        "failed": "Thank you for your time. The answers on the instructions were not right, so the study ends "
                  "here. You may close this page.",
    },
    "min_ms_per_frame": 800,
    "counterbalance_slider": False,
    "catch_trials": 0,
    "questions": [
        {"name": "age", "prompt": "Your age in years (optional)", "options": None, "required": False},
        {"name": "feedback", "prompt": "Anything you would like to tell us about the study? (optional)",
         "options": None, "required": False},
    ],
    "debrief": [
        "Thank you. The robot in this study was a reinforcement-learning agent; some episodes were chosen so "
        "that what it does looks misleading from where you stood. We compare your answers with a model of how "
        "an observer infers what an agent wants.",
    ],
    "completion": {"url": None, "code": None},
}

_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,39}$")
MAX_TEXT = 5000


def _text(field: str, v, *, lo: int = 1, hi: int = MAX_TEXT, optional: bool = False) -> str | None:
    if v is None and optional:
        return None
    if not isinstance(v, str) or not lo <= len(v.strip()) <= hi or "\x00" in v:
        raise InputError(field, _short(v), f"text of {lo} to {hi:,} characters" + (", or null" if optional else ""))
    return v


def _short(v):
    s = repr(v) if not isinstance(v, str) else v
    if len(s) <= 60:
        return v
    return s[:57] + "..."


def _list(field: str, v, lo: int, hi: int) -> list:
    if not isinstance(v, list) or not lo <= len(v) <= hi:
        raise InputError(field, _short(v), f"a list of {lo} to {hi} entries")
    return v


def _keys(field: str, v, allowed: set[str]) -> dict:
    if not isinstance(v, dict):
        raise InputError(field, _short(v), "an object with the keys " + ", ".join(sorted(allowed)))
    extra = sorted(set(v) - allowed)
    if extra:
        raise InputError(f"{field}.{extra[0]}", _short(v[extra[0]]), "not a setting here; the settings are "
                         + ", ".join(sorted(allowed)))
    return v


def _int(field: str, v, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise InputError(field, _short(v), f"a whole number from {lo:,} to {hi:,}")
    return v


def check_config(cfg: Any, source: str | None = None) -> dict:
    """The configuration ``cfg`` (a dict as in :data:`DEFAULT_CONFIG`; missing sections take the
    defaults) with every field checked; an :class:`InputError` naming the first bad one."""
    try:
        return _check(cfg)
    except InputError as e:
        if source is None or e.field is None:
            raise
        raise InputError(e.field, e.value, e.hint, source=source) from None


def _check(cfg: Any) -> dict:
    _keys("config", cfg, set(DEFAULT_CONFIG))
    out = copy.deepcopy(DEFAULT_CONFIG)
    for k, v in cfg.items():
        if isinstance(v, dict) and isinstance(out[k], dict):
            _keys(k, v, set(out[k]))
            out[k].update(v)
        else:
            out[k] = v
    _text("title", out["title"], hi=200)
    d = out["duration_minutes"]
    if isinstance(d, bool) or not isinstance(d, (int, float)) or not math.isfinite(d) or not 1 <= d <= 600:
        raise InputError("duration_minutes", _short(d), "the study's stated duration in minutes, from 1 to 600")
    c = out["consent"]
    for i, p in enumerate(_list("consent.paragraphs", c["paragraphs"], 1, 50)):
        _text(f"consent.paragraphs[{i}]", p)
    for k in ("agree", "decline"):
        _text(f"consent.{k}", c[k], hi=200)
    _text("consent.declined", c["declined"])
    q = out["comprehension"]
    _int("comprehension.attempts", q["attempts"], 1, 10)
    _text("comprehension.failed", q["failed"])
    for i, item in enumerate(_list("comprehension.questions", q["questions"], 0, 20)):
        where = f"comprehension.questions[{i}]"
        _keys(where, item, {"prompt", "options", "answer"})
        for k in ("prompt", "options", "answer"):
            if k not in item:
                raise InputError(f"{where}.{k}", None, "missing; a question has a prompt, its options and the "
                                 "index (from 0) of the right answer")
        _text(f"{where}.prompt", item["prompt"], hi=500)
        opts = _list(f"{where}.options", item["options"], 2, 8)
        for j, o in enumerate(opts):
            _text(f"{where}.options[{j}]", o, hi=200)
        if len(set(opts)) != len(opts):
            raise InputError(f"{where}.options", _short(opts), "options that differ from one another")
        _int(f"{where}.answer", item["answer"], 0, len(opts) - 1)
    _int("min_ms_per_frame", out["min_ms_per_frame"], 0, 60_000)
    if not isinstance(out["counterbalance_slider"], bool):
        raise InputError("counterbalance_slider", _short(out["counterbalance_slider"]), "true or false")
    _int("catch_trials", out["catch_trials"], 0, 20)
    names = set()
    for i, item in enumerate(_list("questions", out["questions"], 0, 30)):
        where = f"questions[{i}]"
        _keys(where, item, {"name", "prompt", "options", "required"})
        name = item.get("name")
        if not isinstance(name, str) or not _NAME.match(name) or name in names:
            raise InputError(f"{where}.name", _short(name), "a name of its own: a letter, then letters, digits or "
                             "'_' (at most 40), different from the other questions'")
        names.add(name)
        _text(f"{where}.prompt", item.get("prompt"), hi=500)
        opts = item.get("options")
        if opts is not None:
            for j, o in enumerate(_list(f"{where}.options", opts, 2, 20)):
                _text(f"{where}.options[{j}]", o, hi=200)
        item.setdefault("options", None)
        req = item.setdefault("required", False)
        if not isinstance(req, bool):
            raise InputError(f"{where}.required", _short(req), "true or false")
    for i, p in enumerate(_list("debrief", out["debrief"], 0, 50)):
        _text(f"debrief[{i}]", p)
    comp = out["completion"]
    url = comp["url"]
    ok = isinstance(url, str) and (re.match(r"^https://[^\s\"'<>]{3,1000}$", url) or
                                   re.match(r"^http://(127\.0\.0\.1|localhost)(:\d+)?/[^\s\"'<>]{0,1000}$", url))
    if url is not None and not ok:
        raise InputError("completion.url", _short(url), "an https:// address to send finished participants to "
                         "(e.g. Prolific's completion link; http only on this machine, 127.0.0.1), or null")
    code = comp["code"]
    if code is not None and (not isinstance(code, str) or not re.match(r"^[A-Za-z0-9_-]{1,64}$", code)):
        raise InputError("completion.code", _short(code), "a completion code of 1 to 64 letters, digits, '_' or '-', "
                         "or null")
    return out


def load_config(path: str | Path | None) -> dict:
    """The checked configuration in JSON file ``path`` (strict JSON), or :data:`DEFAULT_CONFIG`."""
    if path is None:
        return check_config({})
    from ..world.scenario import read_json_file

    return check_config(read_json_file(path, InputError, "study configuration"), source=str(path))
