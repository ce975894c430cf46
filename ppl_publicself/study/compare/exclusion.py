"""The exclusion rule: participants who answered before the observer saw any action."""

from __future__ import annotations

from typing import Mapping

import numpy as np

from ...errors import InputError
from .cache import PosteriorCache
from .variants import Settings, Variant

__all__ = ["EXCLUDE_THRESHOLD", "pre_action_steps", "exclusions", "apply_exclusions"]

#: the exclusion rule's threshold on the mean |p_apple - 0.5| at pre-action steps
EXCLUDE_THRESHOLD = 0.2


def pre_action_steps(cache: PosteriorCache, name: str) -> int:
    """How many steps of episode ``name`` come before the first step at which the observer sees an
    action (``action_observed`` of deterministic BToM): steps ``0 .. k - 1`` are pre-action (all of
    them if the observer never sees an action)."""
    seen = np.flatnonzero(np.asarray(cache.get(Variant("btom", "deterministic"), Settings(), name).action_observed,
                                     dtype=bool))
    return int(seen[0]) if len(seen) else len(cache.episodes[name].actions)


def exclusions(df, pre_steps: Mapping[str, int], threshold: float = EXCLUDE_THRESHOLD):
    """The exclusion rule (see :mod:`ppl_publicself.study.compare`) as a table, one row per participant:
    ``participant, answers, pre_action_answers, mean_abs_dev`` (mean ``|p_apple - 0.5|`` over the
    pre-action answers; NaN if none), ``rule_excludes`` (the rule's verdict), ``excluded`` (whether
    the participant is left out: the verdict, unless the caller turns the rule off) and ``reason``."""
    import pandas as pd

    pre = df["step"].to_numpy() < df["episode"].map(pre_steps).to_numpy()
    dev = np.abs(df["p_apple"].to_numpy() - 0.5)
    rows = []
    for pid, idx in df.groupby("participant", sort=True).indices.items():
        m = pre[idx]
        k = int(m.sum())
        d = float(dev[idx][m].mean()) if k else float("nan")
        bad = bool(k and d > threshold)
        if not k:
            reason = "kept: no answer before the observer sees an action, so the rule cannot judge"
        elif bad:
            reason = (f"excluded: mean |p - 0.5| = {d:.3f} > {threshold:g} over {k} answers given before the observer "
                      "sees any action (the ideal answer there is 0.5)")
        else:
            reason = f"kept: mean |p - 0.5| = {d:.3f} <= {threshold:g} over {k} pre-action answers"
        rows.append({"participant": pid, "answers": int(len(idx)), "pre_action_answers": k, "mean_abs_dev": d,
                     "rule_excludes": bad, "excluded": bad, "reason": reason})
    return pd.DataFrame(rows, columns=["participant", "answers", "pre_action_answers", "mean_abs_dev", "rule_excludes",
                                       "excluded", "reason"])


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
