"""What the student sees: the isovist, and the observation it gives about the far spot.

From the centre of its cell the student sees every point whose line of sight does not cross the
wall. What it learns is the content of the far spot; it sees that spot with probability equal to
the visible fraction of the spot's unit square (as in the original model, where a partly visible
spot is seen or missed at random), and then it sees exactly what stands there.

The visible fraction is computed exactly: the shadow of a convex wall ``R`` seen from ``p`` is
``(cone(p, R) minus hull(p, R)) plus R``, so the hidden area of a square ``Q`` is
``|Q & cone| - |Q & hull| + |Q & R|``, three convex clippings (Sutherland-Hodgman). As in the
original, the wall is shrunk by ``1e-9`` so that a line of sight grazing its edge counts as seen.
"""

from __future__ import annotations

import numpy as np

from ...errors import InputError
from .campus import Campus

__all__ = ["visible_fraction", "observation_table", "N_OBS", "NOT_SEEN"]

_EPS = 1e-9
#: observation symbols: the far spot seen holding FAR_OPTIONS[o] (o = 0, 1, 2), or not seen (3)
N_OBS = 4
NOT_SEEN = 3


def _area(poly: np.ndarray) -> float:
    if len(poly) < 3:
        return 0.0
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull, counter-clockwise (monotone chain)."""
    pts = sorted(set(map(tuple, np.round(points, 15))))
    if len(pts) <= 2:
        return np.array(pts, float)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1], float)


def _clip(subject: np.ndarray, clip: np.ndarray) -> np.ndarray:
    """``subject`` clipped to the convex counter-clockwise polygon ``clip``."""
    out = [tuple(p) for p in subject]
    for i in range(len(clip)):
        a, b = clip[i], clip[(i + 1) % len(clip)]
        inp, out = out, []
        if not inp:
            break

        def side(p):
            return (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])

        for j in range(len(inp)):
            p, q = np.array(inp[j - 1]), np.array(inp[j])
            sp, sq = side(p), side(q)
            if sq >= 0:
                if sp < 0:
                    out.append(tuple(p + (q - p) * (sp / (sp - sq))))
                out.append(tuple(q))
            elif sp >= 0:
                out.append(tuple(p + (q - p) * (sp / (sp - sq))))
    return np.array(out, float).reshape(-1, 2)


def _square(x0: float, y0: float, w: float = 1.0, h: float = 1.0) -> np.ndarray:
    return np.array([[x0, y0], [x0 + w, y0], [x0 + w, y0 + h], [x0, y0 + h]], float)


def visible_fraction(viewpoint, target_cell, walls) -> float:
    """Fraction of the unit square of ``target_cell`` (``(x, y)``) visible from the point
    ``viewpoint`` past ``walls`` (``(x, y, width, height)`` rectangles in cells; at most one)."""
    walls = list(walls)
    if len(walls) > 1:
        raise InputError("walls", walls, "the exact isovist handles one wall (as in every stimulus of the data)")
    target = _square(*target_cell)
    if not walls:
        return 1.0
    x, y, w, h = walls[0]
    R = _square(x + _EPS, y + _EPS, w - 2 * _EPS, h - 2 * _EPS)
    p = np.asarray(viewpoint, float)
    if np.all(R.min(0) <= p) and np.all(p <= R.max(0)):
        return 0.0  # standing inside the wall: nothing is seen
    cone = _hull(np.vstack([p[None], p + 1e4 * (R - p)]))
    hull = _hull(np.vstack([p[None], R]))
    hidden = _area(_clip(target, cone)) - _area(_clip(target, hull)) + _area(_clip(target, R))
    return float(min(1.0, max(0.0, 1.0 - hidden)))


def observation_table(campus: Campus) -> np.ndarray:
    """``O[w, c, o] = P(o | student at c, world w)``: the far spot seen (its content,
    ``o`` = the index in :data:`~.campus.FAR_OPTIONS` of what stands there) with the visible
    fraction of its square, else not seen (:data:`NOT_SEEN`). Wall cells and ``finished`` see
    nothing; a map whose worlds do not differ gives ``NOT_SEEN`` everywhere."""
    n = campus.n_states
    O = np.zeros((campus.n_worlds, n, N_OBS))
    O[:, :, NOT_SEEN] = 1.0
    far = campus.far_spot()
    if far is None:
        return O
    w0 = campus.worlds[0]
    open_ = campus.open_cells()
    fx, fy = w0.cell(far)
    for c in range(n - 1):
        if not open_[c]:
            continue
        cx, cy = w0.cell(c)
        v = visible_fraction((cx + 0.5, cy + 0.5), (fx, fy), campus.walls)
        for w in range(campus.n_worlds):
            O[w, c, w] = v
            O[w, c, NOT_SEEN] = 1.0 - v
    return O
