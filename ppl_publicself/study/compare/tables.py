"""The comparison's tables: r per group, per participant, and the ranking of the variants."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .statistics import bootstrap_r, pearson
from .variants import Variant

__all__ = ["IDENTICAL", "MIN_PARTICIPANTS_CI", "groups", "rows_for", "num", "fmt", "mean_curve_r", "per_participant", "ranking"]

#: curves closer than this at every judged step are called identical (a tie in the ranking)
IDENTICAL = 1e-9


def groups(df) -> list[tuple[str, str | None, np.ndarray]]:
    """(type, episode, row mask): pooled ("all", None), per type (type, None), per episode."""
    out = [("all", None, np.ones(len(df), dtype=bool))]
    types = df["type"].to_numpy()
    eps = df["episode"].to_numpy()
    for t in sorted(set(types)):
        out.append((t, None, types == t))
    for t in sorted(set(types)):
        for e in sorted(set(eps[types == t])):
            out.append((t, e, eps == e))
    return out


#: the fewest participants behind a row for which a bootstrap interval over participants is given
#: (with fewer, resampling them says little: with one, every resample is the same and the
#: "interval" is the point r); below it ``ci_low``/``ci_high`` are null and the run notes why
MIN_PARTICIPANTS_CI = 5


def rows_for(variant: Variant, pred: np.ndarray, df, pid: np.ndarray, counts: np.ndarray, data: str,
              settings: str) -> list[dict[str, Any]]:
    """One row per group of :func:`groups`: Pearson r, its bootstrap interval over participants
    (null with fewer than :data:`MIN_PARTICIPANTS_CI` participants), n and the mean squared difference."""
    y = df["p_apple"].to_numpy()
    rows = []
    for typ, ep, m in groups(df):
        r = pearson(pred[m], y[m])
        enough = len(set(pid[m])) >= MIN_PARTICIPANTS_CI
        lo, hi = bootstrap_r(pred[m], y[m], pid[m], counts) if math.isfinite(r) and enough \
            else (float("nan"), float("nan"))
        rows.append({"model": variant.model, "belief": variant.belief, "type": typ, "episode": ep,
                     "r": num(r), "ci_low": num(lo), "ci_high": num(hi), "n": int(m.sum()),
                     "participants": int(len(set(pid[m]))), "mse": num(float(np.mean((pred[m] - y[m]) ** 2))),
                     "settings": settings, "data": data})
    return rows


def fmt(x, nd: int = 3) -> str:
    """``x`` with ``nd`` decimals for the report; ``"n/a"`` for None or a non-finite float."""
    return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{nd}f}"


def num(x: float):
    """A float for JSON, ``None`` for NaN."""
    return None if x is None or not math.isfinite(x) else float(x)


def mean_curve_r(pred: np.ndarray, df) -> float:
    """r between the model and the people's mean answer per episode-step."""
    g = df.assign(_m=pred).groupby(["episode", "step"])
    return pearson(g["_m"].mean().to_numpy(), g["p_apple"].mean().to_numpy())


def per_participant(variants, preds: dict, df):
    """One row per (participant, variant): Pearson r and mean squared difference over the
    participant's answers (all episodes pooled; default settings)."""
    import pandas as pd

    y = df["p_apple"].to_numpy()
    rows = []
    for pid, idx in df.groupby("participant", sort=True).indices.items():
        for v in variants:
            x = preds[v][idx]
            rows.append({"participant": pid, "model": v.model, "belief": v.belief, "r": pearson(x, y[idx]),
                         "n": int(len(idx)), "mse": float(np.mean((x - y[idx]) ** 2))})
    return pd.DataFrame(rows, columns=["participant", "model", "belief", "r", "n", "mse"])


def ranking(variants, preds: dict, rows: list[dict], df, ses: dict | None = None) -> list[dict[str, Any]]:
    """Variants by pooled r (best first); variants whose curves are identical at every judged step
    share a rank and name each other."""
    pooled = {(r["model"], r["belief"]): r for r in rows if r["type"] == "all"}
    order = sorted(variants, key=lambda v: -(pooled[(v.model, v.belief)]["r"] if pooled[(v.model, v.belief)]["r"]
                                               is not None else -2.0))
    out, rank = [], 0
    for i, v in enumerate(order):
        same = [w.label for w in variants if w != v and float(np.abs(preds[w] - preds[v]).max()) < IDENTICAL]
        if i == 0 or not any(float(np.abs(preds[w] - preds[v]).max()) < IDENTICAL for w in order[:i]):
            rank = i + 1
        p = pooled[(v.model, v.belief)]
        out.append({"rank": rank, "model": v.model, "belief": v.belief, "label": v.label, "r": p["r"],
                    "ci_low": p["ci_low"], "ci_high": p["ci_high"], "n": p["n"], "mse": p["mse"],
                    "r_mean_curve": num(mean_curve_r(preds[v], df)),
                    "max_mc_se": num(float(np.nanmax(ses[v]))) if ses is not None and len(ses[v]) else None,
                    "identical_to": same})
    return out
