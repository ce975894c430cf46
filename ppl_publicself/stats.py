"""Small statistics shared by the package's analyses.

:func:`pearson` is the one Pearson correlation used by the model comparison
(:mod:`ppl_publicself.study.compare`), the simulated-observer study
(:mod:`ppl_publicself.paper.observer_study`) and the food-truck comparison
(:mod:`ppl_publicself.worlds.foodtrucks.paper`).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["pearson", "ZERO_VARIANCE"]

#: a sum of squared deviations at or below this times the number of points counts as zero
#: variance (a standard deviation below 1e-12: float noise on a constant curve, not a signal)
ZERO_VARIANCE = 1e-24


def pearson(x, y) -> float:
    """Pearson r of ``x`` and ``y`` (flattened, as floats).

    NaN when there are fewer than two points or either is constant (its sum of squared deviations
    is at most :data:`ZERO_VARIANCE` times the number of points): a correlation is undefined
    there, and no warning is raised."""
    x, y = np.ravel(np.asarray(x, dtype=float)), np.ravel(np.asarray(y, dtype=float))
    if len(x) < 2:
        return float("nan")
    dx, dy = x - x.mean(), y - y.mean()
    vx, vy = float(dx @ dx), float(dy @ dy)
    if vx <= ZERO_VARIANCE * len(x) or vy <= ZERO_VARIANCE * len(x):
        return float("nan")
    return float(dx @ dy / math.sqrt(vx * vy))
