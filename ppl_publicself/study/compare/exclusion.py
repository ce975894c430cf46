"""The exclusion rules: participants who answered before the observer saw any action (the
paper's rule), who answered faster than a person reads a frame (median reaction time), and, from
the session events of ``experiment export --sessions``, who failed the comprehension check or an
attention check. Each participant's verdict names every rule that fires."""

from __future__ import annotations

from typing import Mapping

import numpy as np

from ...errors import InputError
from .cache import PosteriorCache
from .variants import Settings, Variant

__all__ = ["EXCLUDE_THRESHOLD", "SPEED_RT_MS", "RULES", "pre_action_steps", "exclusions", "apply_exclusions",
           "read_sessions"]

#: the exclusion rule's threshold on the mean |p_apple - 0.5| at pre-action steps
EXCLUDE_THRESHOLD = 0.2
#: the speeding rule: a participant whose median reaction time is below this (ms) is excluded
SPEED_RT_MS = 300.0
#: the rules, in the order the verdicts name them
RULES = ("pre_action", "speeding", "comprehension", "catch")


def read_sessions(path) -> dict:
    """``{participant: {event: {field: value}}}`` from the sessions CSV of ``experiment export
    --sessions`` (columns participant, event, field, value)."""
    import csv
    from pathlib import Path

    p = Path(path)
    if not p.is_file():
        raise InputError("--sessions", str(path), "no such file; give the CSV of `publicself experiment export "
                         "--sessions`")
    out: dict = {}
    try:
        with p.open(newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            if not {"participant", "event", "field", "value"} <= set(reader.fieldnames or []):
                raise InputError("--sessions", str(path), "lacks the columns participant, event, field, value; give "
                                 "the CSV of `publicself experiment export --sessions`")
            for r in reader:
                out.setdefault(r["participant"], {}).setdefault(r["event"], {})[r["field"]] = r["value"]
    except UnicodeDecodeError:
        raise InputError("--sessions", str(path), "not UTF-8 text") from None
    return out


def _session_rules(events: dict) -> tuple[str, str, list[str]]:
    """(comprehension, catch, the rules they fire) of one participant's session events."""
    comp = events.get("comprehension", {})
    comprehension = {"true": "passed", "false": "failed"}.get(comp.get("passed", ""), "")
    if comprehension:
        comprehension += f" ({comp.get('failures', '?')} wrong tries)"
    c = events.get("catch", {})
    catch = f"{c['passed']} of {c['of']}" if "passed" in c and "of" in c else ""
    fired = []
    if comprehension.startswith("failed"):
        fired.append("comprehension")
    if catch and c["passed"] != c["of"]:
        fired.append("catch")
    return comprehension, catch, fired


def pre_action_steps(cache: PosteriorCache, name: str) -> int:
    """How many steps of episode ``name`` come before the first step at which the observer sees an
    action (``action_observed`` of deterministic BToM): steps ``0 .. k - 1`` are pre-action (all of
    them if the observer never sees an action)."""
    seen = np.flatnonzero(np.asarray(cache.get(Variant("btom", "deterministic"), Settings(), name).action_observed,
                                     dtype=bool))
    return int(seen[0]) if len(seen) else len(cache.episodes[name].actions)


def exclusions(df, pre_steps: Mapping[str, int], threshold: float = EXCLUDE_THRESHOLD, *,
               sessions: Mapping | None = None, min_rt_ms: float = SPEED_RT_MS):
    """The exclusion rule (see :mod:`ppl_publicself.study.compare`) as a table, one row per participant:
    ``participant, answers, pre_action_answers, mean_abs_dev`` (mean ``|p_apple - 0.5|`` over the
    pre-action answers; NaN if none), ``median_rt_ms``, ``comprehension`` and ``catch`` (from
    ``sessions``, :func:`read_sessions`; empty without), ``rules`` (the rules of :data:`RULES` that
    fire, ``;``-separated), ``rule_excludes`` (whether any fires), ``excluded`` (whether the
    participant is left out: the verdict, unless the caller turns the rules off) and ``reason``."""
    import pandas as pd

    pre = df["step"].to_numpy() < df["episode"].map(pre_steps).to_numpy()
    dev = np.abs(df["p_apple"].to_numpy() - 0.5)
    rt = df["rt_ms"].to_numpy(dtype=float) if "rt_ms" in df.columns else np.full(len(df), np.nan)
    rows = []
    for pid, idx in df.groupby("participant", sort=True).indices.items():
        m = pre[idx]
        k = int(m.sum())
        d = float(dev[idx][m].mean()) if k else float("nan")
        times = rt[idx][np.isfinite(rt[idx])]
        med = float(np.median(times)) if len(times) else float("nan")
        comprehension, catch, session_fired = _session_rules((sessions or {}).get(pid, {}))
        why = {}  # rule -> why it excludes
        if k and d > threshold:
            why["pre_action"] = (f"mean |p - 0.5| = {d:.3f} > {threshold:g} over {k} answers given before the "
                                 "observer sees any action (the ideal answer there is 0.5)")
        if min_rt_ms > 0 and len(times) and med < min_rt_ms:
            why["speeding"] = f"median reaction time {med:.0f} ms < {min_rt_ms:g} ms (faster than a frame is read)"
        if "comprehension" in session_fired:
            why["comprehension"] = f"the comprehension check was {comprehension}"
        if "catch" in session_fired:
            why["catch"] = f"attention checks passed: {catch}"
        if why:
            reason = "excluded: " + "; ".join(why[r] for r in RULES if r in why)
        elif not k:
            reason = "kept: no answer before the observer sees an action, so the rule cannot judge"
        else:
            reason = f"kept: mean |p - 0.5| = {d:.3f} <= {threshold:g} over {k} pre-action answers"
        rows.append({"participant": pid, "answers": int(len(idx)), "pre_action_answers": k, "mean_abs_dev": d,
                     "median_rt_ms": med, "comprehension": comprehension, "catch": catch,
                     "rules": ";".join(r for r in RULES if r in why), "rule_excludes": bool(why),
                     "excluded": bool(why), "reason": reason})
    return pd.DataFrame(rows, columns=["participant", "answers", "pre_action_answers", "mean_abs_dev", "median_rt_ms",
                                       "comprehension", "catch", "rules", "rule_excludes", "excluded", "reason"])


def apply_exclusions(raw, excl, exclude: bool, threshold: float, source: str):
    """The judgments ``raw`` without the participants the rule excludes (``excl`` from
    :func:`exclusions`), and the table with its verdicts; with ``exclude=False`` everybody is
    kept and each reason says what the rule would have done. An
    :class:`~ppl_publicself.errors.InputError` (naming ``source``) if nobody is left."""
    if exclude:
        gone = set(excl.loc[excl["excluded"], "participant"])
        df = raw[~raw["participant"].isin(gone)].reset_index(drop=True)
        if not len(df):
            raise InputError("judgments", source,
                             f"every participant ({len(excl)}) was excluded by the exclusion rule (mean |p - 0.5| > "
                             f"{threshold:g} before the observer sees any action); look at exclusions, or "
                             "turn the rule off with --no-exclude")
        return df, excl
    verdict = np.where(excl["excluded"], "would have been excluded", "would have been kept")
    excl["reason"] = [f"kept: the exclusion rule is off (--no-exclude); it {w}: {r.split(': ', 1)[1]}"
                      for w, r in zip(verdict, excl["reason"])]
    excl["excluded"] = False
    return raw.reset_index(drop=True), excl
