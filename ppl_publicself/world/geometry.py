"""Vectorised visibility geometry: view cones, wall occlusion, the observer's area, ray casting.

Every function broadcasts over leading dimensions and accepts numpy arrays or torch tensors
(the result has the type of the inputs), so the models can test many hypotheses at once:
``in_cone(pose_xy[:, None], heading[:, None], cells[None])`` is a ``(T, cells)`` boolean table.
Points are ``(..., 2)`` arrays of ``(x, y)`` in field units; headings are radians.
Borders are inclusive: a point exactly at the view range, on the cone's edge or on the
area's border counts as seen.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "in_cone",
    "occluded",
    "visible",
    "in_area",
    "cast_rays",
    "HIT_NONE",
    "HIT_APPLE",
    "HIT_PEAR",
    "HIT_WALL",
]

#: Codes of what a ray hits first.
HIT_NONE, HIT_APPLE, HIT_PEAR, HIT_WALL = -1, 0, 1, 2

_EPS = 1e-9


def _is_torch(*xs) -> bool:
    return any(type(x).__module__.startswith("torch") for x in xs)


def _lib(*xs):
    if _is_torch(*xs):
        import torch

        return torch
    return np


def _asarray(x, like_torch: bool, ref=None):
    if like_torch:
        import torch

        if isinstance(x, torch.Tensor):
            return x
        dtype = ref.dtype if ref is not None and ref.is_floating_point() else torch.float64
        device = ref.device if ref is not None else None
        return torch.as_tensor(np.asarray(x, dtype=float), dtype=dtype, device=device)
    return np.asarray(x, dtype=float)


def _first_tensor(*xs):
    for x in xs:
        if type(x).__module__.startswith("torch"):
            return x
    return None


def in_cone(origin, heading, points, fov: float, view_range: float):
    """Whether ``points`` lie in the view cone of an eye at ``origin`` facing ``heading``.

    Parameters
    ----------
    origin : (..., 2) array
        Eye positions.
    heading : (...) array
        Facing directions, radians counterclockwise from +x.
    points : (..., 2) array
        Points to test (broadcast against ``origin``).
    fov : float
        Full angle of view, radians.
    view_range : float
        View distance (inclusive).

    Returns
    -------
    (...) boolean array; walls are not considered (see :func:`visible`).
    """
    t = _is_torch(origin, heading, points)
    ref = _first_tensor(origin, heading, points)
    xp = _lib(origin, heading, points)
    origin, heading, points = (_asarray(a, t, ref) for a in (origin, heading, points))
    d = points - origin
    dx, dy = d[..., 0], d[..., 1]
    dist = xp.sqrt(dx * dx + dy * dy)
    along = dx * xp.cos(heading) + dy * xp.sin(heading)
    cos_half = math.cos(fov / 2.0)
    return (dist <= view_range + _EPS) & (along >= dist * cos_half - _EPS)


def _cross(ax, ay, bx, by):
    return ax * by - ay * bx


def occluded(origin, points, walls):
    """Whether the sight line from ``origin`` to ``points`` crosses any wall segment.

    ``walls`` is an ``(S, 2, 2)`` array of segments; touching a wall (an endpoint included)
    blocks the view. With no walls nothing is occluded.
    """
    t = _is_torch(origin, points)
    ref = _first_tensor(origin, points)
    xp = _lib(origin, points)
    origin, points = _asarray(origin, t, ref), _asarray(points, t, ref)
    w = _asarray(walls, t, ref).reshape(-1, 2, 2)
    if w.shape[0] == 0:
        shape = xp.broadcast_shapes(tuple(origin.shape[:-1]), tuple(points.shape[:-1]))
        return xp.zeros(shape, dtype=bool) if xp is np else xp.zeros(shape, dtype=xp.bool, device=origin.device)
    p0 = origin[..., None, :]
    r = (points - origin)[..., None, :]
    q0, s = w[:, 0, :], w[:, 1, :] - w[:, 0, :]
    qp = q0 - p0
    denom = _cross(r[..., 0], r[..., 1], s[:, 0], s[:, 1])
    parallel = xp.abs(denom) < 1e-12
    safe = xp.where(parallel, xp.ones_like(denom), denom)
    tt = _cross(qp[..., 0], qp[..., 1], s[:, 0], s[:, 1]) / safe
    uu = _cross(qp[..., 0], qp[..., 1], r[..., 0], r[..., 1]) / safe
    hit = (~parallel) & (tt >= -_EPS) & (tt <= 1 + _EPS) & (uu >= -_EPS) & (uu <= 1 + _EPS)
    return hit.any(-1)


def visible(origin, heading, points, fov: float, view_range: float, walls=()):
    """In the view cone and not behind a wall: :func:`in_cone` and not :func:`occluded`."""
    seen = in_cone(origin, heading, points, fov, view_range)
    if len(walls) == 0:
        return seen
    return seen & ~occluded(origin, points, walls)


def in_area(points, bounds):
    """Whether ``points`` lie in the rectangle ``bounds = (x_min, x_max, y_min, y_max)`` (inclusive)."""
    t = _is_torch(points)
    points = _asarray(points, t, _first_tensor(points))
    x, y = points[..., 0], points[..., 1]
    x0, x1, y0, y1 = bounds
    return (x >= x0 - _EPS) & (x <= x1 + _EPS) & (y >= y0 - _EPS) & (y <= y1 + _EPS)


def cast_rays(origin, heading, fov: float, n_rays: int, view_range: float, segments, circles, kinds, radius: float):
    """Cast ``n_rays`` rays across the angle of view; report what each hits first.

    Rays are ordered left to right as the eye sees them (first ray at ``heading + fov/2``).
    Fruits are circles of ``radius`` centred at ``circles`` (``(F, 2)``) whose ``kinds`` are
    0 (apple) or 1 (pear); ``segments`` (``(S, 2, 2)``) are walls. Numpy only.

    Returns
    -------
    depth : (..., n_rays) float array
        Distance to the first hit, clipped to ``view_range``.
    hit : (..., n_rays) int array
        :data:`HIT_APPLE`, :data:`HIT_PEAR`, :data:`HIT_WALL` or :data:`HIT_NONE` (nothing in range).
    """
    origin = np.asarray(origin, dtype=float)
    heading = np.asarray(heading, dtype=float)
    offsets = np.linspace(fov / 2.0, -fov / 2.0, n_rays)
    ang = heading[..., None] + offsets
    dx, dy = np.cos(ang), np.sin(ang)  # (..., R)
    ox, oy = origin[..., 0, None], origin[..., 1, None]
    best = np.full(ang.shape, np.inf)
    hit = np.full(ang.shape, HIT_NONE, dtype=np.int64)

    seg = np.asarray(segments, dtype=float).reshape(-1, 2, 2)
    if seg.shape[0]:
        q0x, q0y = seg[:, 0, 0], seg[:, 0, 1]
        sx, sy = seg[:, 1, 0] - q0x, seg[:, 1, 1] - q0y
        qpx, qpy = q0x - ox[..., None], q0y - oy[..., None]  # (..., 1, S)
        denom = _cross(dx[..., None], dy[..., None], sx, sy)  # (..., R, S)
        with np.errstate(divide="ignore", invalid="ignore"):
            tt = _cross(qpx, qpy, sx, sy) / denom
            uu = _cross(qpx, qpy, dx[..., None], dy[..., None]) / denom
        ok = (np.abs(denom) > 1e-12) & (tt >= 0) & (uu >= -_EPS) & (uu <= 1 + _EPS)
        tw = np.where(ok, tt, np.inf).min(-1)
        closer = tw < best
        best = np.where(closer, tw, best)
        hit = np.where(closer, HIT_WALL, hit)

    c = np.asarray(circles, dtype=float).reshape(-1, 2)
    if c.shape[0]:
        kinds = np.asarray(kinds, dtype=np.int64)
        mx, my = ox[..., None] - c[:, 0], oy[..., None] - c[:, 1]  # (..., 1, F)
        b = mx * dx[..., None] + my * dy[..., None]  # (..., R, F)
        cc = mx * mx + my * my - radius * radius
        disc = b * b - cc
        root = np.sqrt(np.maximum(disc, 0.0))
        t1 = -b - root
        t2 = -b + root
        tf = np.where(t1 >= 0, t1, np.where(t2 >= 0, 0.0, np.inf))  # inside a fruit: depth 0
        tf = np.where(disc >= 0, tf, np.inf)
        idx = tf.argmin(-1)
        tmin = np.take_along_axis(tf, idx[..., None], -1)[..., 0]
        closer = tmin < best
        best = np.where(closer, tmin, best)
        hit = np.where(closer, kinds[idx], hit)

    far = best > view_range
    hit = np.where(far, HIT_NONE, hit)
    depth = np.minimum(best, view_range)
    return depth, hit
