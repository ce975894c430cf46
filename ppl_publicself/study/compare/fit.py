"""Fitting the settings by leave-one-episode-out cross-validation on a grid."""

from __future__ import annotations

import itertools
import math
from typing import Any, Mapping, Sequence

import numpy as np

from ...errors import InputError
from .cache import PosteriorCache, predictions
from .statistics import pearson
from .variants import Settings, Variant

__all__ = ["FIT_PARAMS", "DEFAULT_GRID", "parse_grid", "grid_points", "fit_loeo"]

#: the settings the fit may search, and their ranges
FIT_PARAMS = {"rationality": (0.0, 1000.0), "p_detect": (0.0, 1.0), "q_away": (0.0, 1.0), "prior_apple": (0.0, 1.0)}
#: the default fit grid: rationality only
DEFAULT_GRID = {"rationality": (0.25, 0.5, 1.0, 2.0, 4.0)}


def parse_grid(items: Sequence[str] | Mapping[str, Sequence[float]] | None) -> dict[str, tuple[float, ...]]:
    """A fit grid from ``["rationality=0.5,1,2", "p_detect=0.6,0.8"]`` (or a mapping); parameters
    not named keep their default value. ``None`` gives :data:`DEFAULT_GRID`."""
    if items is None:
        return dict(DEFAULT_GRID)
    if isinstance(items, Mapping):
        pairs = [(k, list(v)) for k, v in items.items()]
    else:
        pairs = []
        for it in items:
            name, eq, vals = str(it).partition("=")
            if not eq:
                raise InputError("--grid", it, "write NAME=V1,V2,... e.g. rationality=0.5,1,2,4")
            try:
                pairs.append((name.strip(), [float(v) for v in vals.split(",") if v.strip()]))
            except ValueError:
                raise InputError("--grid", it, "the values must be numbers separated by commas, e.g. rationality=0.5,1,2") from None
    grid = {}
    for name, vals in pairs:
        if name not in FIT_PARAMS:
            raise InputError("--grid", name, f"unknown setting; the fit can search {', '.join(FIT_PARAMS)}")
        lo, hi = FIT_PARAMS[name]
        if not vals or any(not (math.isfinite(v) and lo <= v <= hi) for v in vals):
            raise InputError(f"--grid {name}", vals, f"give at least one value, each from {lo:g} to {hi:g}")
        if name == "prior_apple" and any(v in (0.0, 1.0) for v in vals):
            raise InputError(f"--grid {name}", vals, "a prior of 0 or 1 leaves nothing to infer; use values inside (0, 1)")
        grid[name] = tuple(dict.fromkeys(float(v) for v in vals))
    return grid


def grid_points(grid: Mapping[str, Sequence[float]], base: Settings, belief: str) -> list[Settings]:
    """The grid's settings for a variant of ``belief`` (``p_detect``, ``q_away`` dropped for
    deterministic beliefs, where they do not enter), without duplicates."""
    names = [n for n in grid if belief == "probabilistic" or n not in ("p_detect", "q_away")]
    pts, seen = [], set()
    for combo in itertools.product(*(grid[n] for n in names)):
        s = Settings(**{**vars(base), **dict(zip(names, combo))})
        if s.key(belief) not in seen:
            seen.add(s.key(belief))
            pts.append(s)
    return pts


def fit_loeo(cache: PosteriorCache, variant: Variant, df, grid: Mapping[str, Sequence[float]], *,
             base: Settings = Settings(), score: str = "mse", progress: bool = False) -> dict[str, Any]:
    """Leave-one-episode-out fit of ``variant``'s settings on ``grid`` (see :mod:`ppl_publicself.study.compare`).
    Returns ``pred`` (the held-out prediction of every row), ``folds`` (per held-out episode: the
    chosen settings and the training score) and ``points`` (the grid)."""
    from tqdm.auto import tqdm

    if score not in ("mse", "r"):
        raise InputError("fit_score", score, "use mse (mean squared difference) or r (pooled Pearson r)")
    pts = grid_points(grid, base, variant.belief)
    y = df["p_apple"].to_numpy()
    eps = df["episode"].to_numpy()
    names = sorted(set(eps))
    if len(names) < 2:
        raise InputError("--fit", "on", "leave-one-episode-out fitting needs judgments on at least two episodes")
    preds = []
    for s in tqdm(pts, desc=f"fit {variant.label}", unit="point", disable=not progress, leave=False):
        preds.append(predictions(cache, variant, s, df)[0])
    held = np.empty(len(df))
    folds = []
    for name in names:
        train = eps != name
        scores = []
        for p in preds:
            if score == "mse":
                scores.append(float(np.mean((p[train] - y[train]) ** 2)))
            else:
                r = pearson(p[train], y[train])
                scores.append(-r if math.isfinite(r) else math.inf)
        best = int(np.argmin(scores))  # the first of equal scores: the grid's order breaks ties
        held[~train] = preds[best][~train]
        folds.append({"held_out": name, "settings": {k: getattr(pts[best], k) for k in vars(pts[best])
                                                     if variant.belief == "probabilistic" or k not in ("p_detect", "q_away")},
                      "train_score": scores[best] if score == "mse" else -scores[best], "score": score})
    return {"pred": held, "folds": folds, "points": [s.text(variant.belief) for s in pts]}
