"""Belief features ``phi``: what ``pi_meta`` reads about a believer's knowledge.

``phi(pose, velocity, known_fruits, intention)`` turns one or many hypotheses about a believer
(the actor itself, or the actor as some observer models it) into fixed-length vectors:

=========  ==========================================================================
slice      content
=========  ==========================================================================
0:2        velocity in the actor's frame (forward, leftward), over the top speed
2:4        heading as ``cos, sin``
4:6        position in the field, ``x / cols, y / rows``
6:         ``2 * n_slots`` fruit slots of 6 numbers each, *target slots first*:
           known flag, forward and leftward offset in the actor's frame over the view
           range, distance over the view range, cosine and sine of the bearing
=========  ==========================================================================

A fruit is a *target* when its kind equals the intention (0 apple, 1 pear). Within each group the
known fruits come first, nearest first (ties by scenario order); unknown fruits and empty slots
are all zeros. Because the slots are defined by "target or not" and never by the kind itself,
swapping apples and pears in the belief and the intention gives the same vector, exactly:

``phi(p, v, (xy, kind, known), 1) == phi(p, v, (xy, 1 - kind, known), 0)``

so one network serves both intentions. All inputs broadcast over leading (hypothesis)
dimensions; numpy arrays give numpy, torch tensors give torch.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["phi", "KnownFruits", "feature_dim", "feature_names", "N_SELF", "SLOT_FEATURES", "N_SLOTS"]

N_SELF = 6
SLOT_FEATURES = ("known", "forward", "left", "distance", "cos_bearing", "sin_bearing")
N_SLOTS = 2  #: slots per group (targets, others): the paper's two fruits of each kind


class KnownFruits(NamedTuple):
    """What a believer knows about the fruits: positions ``(..., F, 2)``, kinds ``(..., F)``
    (0 apple, 1 pear) and a ``known`` mask ``(..., F)``; unknown fruits' positions are ignored."""

    xy: object
    kind: object
    known: object


def feature_dim(n_slots: int = N_SLOTS) -> int:
    """Length of a ``phi`` vector."""
    return N_SELF + 2 * n_slots * len(SLOT_FEATURES)


def feature_names(n_slots: int = N_SLOTS) -> list[str]:
    """Names of the entries of a ``phi`` vector, in order."""
    names = ["v_forward", "v_left", "cos_heading", "sin_heading", "x", "y"]
    for group in ("target", "other"):
        for i in range(n_slots):
            names += [f"{group}{i}_{f}" for f in SLOT_FEATURES]
    return names


def phi(pose, velocity, known_fruits, intention, *, field=(25, 7), speed: float = 1.0,
        view_range: float = 10.0, n_slots: int = N_SLOTS):
    """Belief feature vectors, ``(..., feature_dim(n_slots))``.

    Parameters
    ----------
    pose : (..., 3) array
        ``x, y, heading`` (radians) of the actor in each hypothesis.
    velocity : (..., 2) array
        The actor's velocity.
    known_fruits : :class:`KnownFruits` or ``(xy, kind, known)``
        Fruit positions ``(..., F, 2)``, kinds ``(..., F)`` (0 apple, 1 pear), known mask ``(..., F)``.
    intention : int or (...) array
        0 (apple) or 1 (pear): which kind fills the target slots.
    field : (cols, rows)
        Field size, to scale positions.
    speed, view_range : float
        Scales for velocity and for fruit offsets.
    n_slots : int
        Slots per group; a group with more fruits than slots keeps the nearest known ones.
    """
    xy, kind, known = known_fruits
    xp, dtype, arr = _backend(pose, velocity, xy, kind, known, intention)
    pose, velocity, xy = arr(pose), arr(velocity), arr(xy)
    kind = arr(kind, xp.int64)
    known = arr(known, xp.bool_ if xp is np else xp.bool)
    intention = arr(intention, xp.int64)

    batch = _broadcast_shape(xp, pose.shape[:-1], velocity.shape[:-1], xy.shape[:-2], kind.shape[:-1],
                             known.shape[:-1], intention.shape)
    x, y, h = pose[..., 0], pose[..., 1], pose[..., 2]
    c, s = xp.cos(h), xp.sin(h)
    vx, vy = velocity[..., 0], velocity[..., 1]
    cols, rows = field
    self_feats = [(c * vx + s * vy) / speed, (-s * vx + c * vy) / speed, c, s, x / cols, y / rows]
    self_feats = [_expand(xp, f, batch) for f in self_feats]

    dx = xy[..., 0] - x[..., None]
    dy = xy[..., 1] - y[..., None]
    fwd = (c[..., None] * dx + s[..., None] * dy)
    left = (-s[..., None] * dx + c[..., None] * dy)
    dist = xp.sqrt(dx * dx + dy * dy)
    safe = xp.where(dist > 0, dist, xp.ones_like(dist))
    cb, sb = fwd / safe, left / safe
    cb = xp.where(dist > 0, cb, xp.ones_like(cb))
    per_fruit = xp.stack([xp.ones_like(dist), fwd / view_range, left / view_range, dist / view_range, cb, sb], -1)
    # slot blocks per kind, computed once without the intention's dimensions; the intention
    # only decides which block comes first (so swapping kinds and intention is exact)
    batch0 = _broadcast_shape(xp, pose.shape[:-1], velocity.shape[:-1], xy.shape[:-2], kind.shape[:-1],
                              known.shape[:-1])
    blocks = _slot_blocks(xp, per_fruit, dist, xy, kind, known, tuple(batch0), n_slots, dtype)
    first = (intention == 0)[..., None]
    target = xp.where(first, blocks[0], blocks[1])
    other = xp.where(first, blocks[1], blocks[0])
    width = target.shape[-1]
    target = _expand(xp, target, tuple(batch) + (width,))
    other = _expand(xp, other, tuple(batch) + (width,))
    return _cat(xp, [xp.stack(self_feats, -1), target, other], -1)


def _backend(pose, velocity, xy, kind, known, intention):
    """The array module of ``phi``'s inputs (torch if any of them is a torch object, else numpy),
    the float dtype of its result and a converter to that module (floats to that dtype, on the
    device of the first tensor among the float inputs)."""
    use_torch = any(type(a).__module__.startswith("torch") for a in (pose, velocity, xy, kind, known, intention))
    if use_torch:
        import torch

        ref = next(a for a in (pose, velocity, xy) if isinstance(a, torch.Tensor)) if any(
            isinstance(a, torch.Tensor) for a in (pose, velocity, xy)) else None
        dtype = ref.dtype if ref is not None and ref.is_floating_point() else torch.float32

        def arr(a, dt=None):
            return torch.as_tensor(a, dtype=dt or dtype, device=ref.device if ref is not None else None)

        return torch, dtype, arr
    dtype = np.result_type(np.asarray(pose).dtype, np.float32)

    def arr(a, dt=None):
        return np.asarray(a, dtype=dt or dtype)

    return np, dtype, arr


def _slot_blocks(xp, per_fruit, dist, xy, kind, known, batch0: tuple, n_slots: int, dtype) -> list:
    """The slot features of each kind (apple, then pear): the ``n_slots`` nearest known fruits of
    that kind, flattened to ``batch0 + (n_slots * len(SLOT_FEATURES),)``, zeros for empty slots."""
    F = xy.shape[-2]
    shape_f = batch0 + (F,)
    per_fruit = _expand(xp, per_fruit, shape_f + (len(SLOT_FEATURES),))
    known_b = _expand(xp, known, shape_f)
    kind_b = _expand(xp, kind, shape_f)
    dist_b = _expand(xp, dist, shape_f)
    big = 1e12  # the key of a fruit of the other kind (unknown ones of this kind carry +1e7)
    blocks = []
    # fruits less than 1e-3 apart in distance are taken in order of position (x, then y), not of
    # their index, so that the features do not depend on how fruits of one kind are numbered
    f64 = xp.float64
    near = xp.floor(_cast(xp, dist_b, f64) * 1e3)
    tie = _expand(xp, (_cast(xp, xy[..., 0], f64) + 1e3) * 1e-4 + (_cast(xp, xy[..., 1], f64) + 1e3) * 1e-8, shape_f)
    for k in (0, 1):
        key = xp.where(kind_b == k, xp.where(known_b, near, near + 1e7), xp.full_like(dist_b, big)) + tie
        if F < n_slots:  # pad with empty fruits
            pad = batch0 + (n_slots - F,)
            key = _cat(xp, [key, xp.full(pad, 2 * big, dtype=key.dtype) if xp is np else
                            xp.full(pad, 2 * big, dtype=key.dtype, device=key.device)], -1)
        order = _argsort(xp, key)[..., :n_slots]
        slot_key = _take(xp, key, order)
        ok = slot_key < 1e7  # of kind k and known (unknown members carry +1e7, others 1e12)
        if F:
            idx = xp.clip(order, 0, F - 1) if xp is np else order.clamp(0, F - 1)
            feats = _take_rows(xp, per_fruit, idx) * _cast(xp, ok, per_fruit.dtype)[..., None]
        else:
            feats = xp.zeros(batch0 + (n_slots, len(SLOT_FEATURES)), dtype=dtype)
        blocks.append(feats.reshape(batch0 + (n_slots * len(SLOT_FEATURES),)))
    return blocks


# --------------------------------------------------------------------------- array helpers
def _broadcast_shape(xp, *shapes):
    return np.broadcast_shapes(*(tuple(s) for s in shapes))  # shapes only (10x faster than torch's)


def _expand(xp, a, shape):
    if xp is np:
        return np.broadcast_to(a, shape)
    return a.expand(shape)


def _cat(xp, arrs, axis):
    if xp is np:
        return np.concatenate(arrs, axis)
    import torch

    return torch.cat(arrs, axis)


def _argsort(xp, key):
    if xp is np:
        return np.argsort(key, axis=-1, kind="stable")
    return key.argsort(dim=-1, stable=True)


def _take(xp, a, idx):
    """``a[..., idx]`` along the last axis (``a``: (..., F), ``idx``: (..., S))."""
    if xp is np:
        return np.take_along_axis(a, idx, axis=-1)
    return a.gather(-1, idx)


def _take_rows(xp, a, idx):
    """Rows of ``a`` (..., F, D) picked by ``idx`` (..., S): (..., S, D)."""
    if xp is np:
        return np.take_along_axis(a, np.broadcast_to(idx[..., None], idx.shape + (a.shape[-1],)), axis=-2)
    return a.gather(-2, idx[..., None].expand(idx.shape + (a.shape[-1],)))


def _cast(xp, a, dtype):
    if xp is np:
        return a.astype(dtype)
    return a.to(dtype)

