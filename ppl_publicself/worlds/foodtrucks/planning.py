"""The student's policy in the food-truck world: a POMDP solved on a discretised belief space.

This plays the role that ``pi_meta`` plays in the fruit field: the action likelihood of the
theory-of-mind models. The student's state is its cell and its belief over the possible worlds
(what stands in the far spot). Beliefs are interpolated on Freudenthal's triangulation of the
simplex (Lovejoy 1991) with ``grid`` steps per edge, as in the original model: the value at a
belief is the barycentric mix of the values at the corners of the simplex cell it falls in.
Value iteration runs for ``iterations`` sweeps from zero with the greedy (max) backup and a
discount; the Boltzmann policy with rationality ``beta`` is then taken from the interpolated Q
at any belief, so a sweep over ``beta`` reuses one solution (:func:`solve` is cached).

Rewards: every action but *stay* costs ``move_cost`` (eating too); eating at a truck gives its
utility and ends the walk. Utilities range over a grid (``utilities``, default
``-20, 0, ..., 100``) for each of K, L and M, which makes ``len(grid) ** 3`` desire hypotheses.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ...errors import InputError
from .campus import ACTIONS, EAT, Campus
from .isovist import observation_table

__all__ = ["PlannerSettings", "BeliefGrid", "Solution", "solve", "brute_force_q", "UTILITY_GRID"]

#: the original's utility values per truck; desire ratings 1..7 index them
UTILITY_GRID = tuple(-20.0 + 20.0 * k for k in range(7))


@dataclass(frozen=True)
class PlannerSettings:
    """How the student plans: belief grid steps, value-iteration sweeps, discount, cost of a move."""

    grid: int = 6
    iterations: int = 50
    discount: float = 0.99
    move_cost: float = 1.0
    utilities: tuple[float, ...] = UTILITY_GRID

    def __post_init__(self):
        for name, v, lo, hi in (("grid", self.grid, 1, 30), ("iterations", self.iterations, 1, 10_000)):
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or not lo <= v <= hi:
                raise InputError(f"planner.{name}", v, f"use a whole number from {lo} to {hi}")
        if not (isinstance(self.discount, (int, float)) and 0 < self.discount <= 1):
            raise InputError("planner.discount", self.discount, "use a number in (0, 1]")
        if not (isinstance(self.move_cost, (int, float)) and np.isfinite(self.move_cost) and self.move_cost >= 0):
            raise InputError("planner.move_cost", self.move_cost, "use a finite number >= 0")
        u = np.asarray(self.utilities, float)
        if u.ndim != 1 or not 1 <= len(u) <= 20 or not np.all(np.isfinite(u)):
            raise InputError("planner.utilities", self.utilities, "use 1 to 20 finite utility values")

    def desire_grid(self) -> np.ndarray:
        """``(G, 3)`` utility vectors (K varies fastest, as in the original) and their ranks 1..n."""
        n = len(self.utilities)
        idx = np.array(list(itertools.product(range(n), repeat=3)))[:, ::-1]
        return np.asarray(self.utilities, float)[idx], idx + 1


class BeliefGrid:
    """Freudenthal triangulation of the belief simplex over ``n`` worlds, ``k`` steps per edge."""

    def __init__(self, n: int, k: int):
        self.n, self.k = n, k
        # corners in the "g" coordinates g_i = k * (b_i + ... + b_n): k = g_1 >= g_2 >= ... >= g_n >= 0
        pts = [(k,) + tail for tail in itertools.product(range(k + 1), repeat=n - 1)
               if all(a >= b for a, b in zip((k,) + tail, tail))]
        self.g = np.array(pts, int)
        self.index = {tuple(p): i for i, p in enumerate(self.g)}
        self.points = self.to_belief(self.g)

    def __len__(self):
        return len(self.g)

    def to_belief(self, g: np.ndarray) -> np.ndarray:
        g = np.asarray(g, float)
        return (g - np.concatenate([g[..., 1:], np.zeros(g.shape[:-1] + (1,))], -1)) / self.k

    def weights(self, b: np.ndarray) -> np.ndarray:
        """``(m, len(self))`` barycentric weights of beliefs ``b`` (``(m, n)``) on the corners."""
        b = np.atleast_2d(np.asarray(b, float))
        g = self.k * np.cumsum(b[:, ::-1], 1)[:, ::-1]
        base = np.floor(g + 1e-9)
        d = np.clip(g - base, 0.0, 1.0)
        W = np.zeros((len(b), len(self)))
        for m in range(len(b)):
            order = np.argsort(-d[m], kind="stable")
            ds = d[m][order]
            v = base[m].copy()
            lam = np.empty(self.n)
            lam[1:] = ds[:-1] - ds[1:]
            lam[0] = 1 - lam[1:].sum()
            corners = [v.copy()]
            for j in range(self.n - 1):
                v[order[j]] += 1
                corners.append(v.copy())
            for c, l in zip(corners, lam):
                if l > 0:
                    key = tuple(int(x) for x in np.clip(c, 0, self.k))
                    if key not in self.index:
                        raise InputError("belief", b[m].tolist(), "a belief must be a probability vector")
                    W[m, self.index[key]] += l
        return W / W.sum(1, keepdims=True)


@dataclass(frozen=True)
class Solution:
    """``Q[g, i, c, a]``: value of action ``a`` in cell ``c`` at belief-grid corner ``i`` for
    desire ``g``; ``grid`` the :class:`BeliefGrid`; ``desires`` the ``(G, 3)`` utility vectors."""

    campus: Campus
    settings: PlannerSettings
    grid: BeliefGrid
    Q: np.ndarray
    desires: np.ndarray
    ranks: np.ndarray

    def q_at(self, beliefs: np.ndarray, cell: int) -> np.ndarray:
        """``(G, m, n_actions)`` Q interpolated at beliefs ``(m, n_worlds)`` in ``cell``."""
        W = self.grid.weights(beliefs)
        return np.einsum("mi,gia->gma", W, self.Q[:, :, cell, :])


def _belief_transitions(campus: Campus, grid: BeliefGrid):
    """Sparse ``P[a]`` over states ``(corner, cell)``: the next cell, the observation there and
    the updated belief, split over the corners of its simplex cell."""
    import scipy.sparse as sp

    T = campus.transitions()  # (W, A, C, C)
    O = observation_table(campus)  # (W, C, O)
    B = grid.points  # (I, W)
    I, C, A = len(grid), campus.n_states, len(ACTIONS)
    ok = np.flatnonzero(campus.open_cells())
    mats = []
    for a in range(A):
        rows, cols, vals = [], [], []
        for c in ok:
            nxt = np.flatnonzero(T[:, a, c, :].sum(0) > 0)
            for c2 in nxt:
                # joint[i, w, o] = b_i(w) P(c2 | c, a, w) P(o | c2, w)
                joint = B[:, :, None] * T[None, :, a, c, c2, None] * O[None, :, c2, :]
                mass = joint.sum(1)  # (I, O)
                for o in np.flatnonzero(mass.sum(0) > 0):
                    live = np.flatnonzero(mass[:, o] > 0)
                    post = joint[live, :, o] / mass[live, o, None]
                    Wt = grid.weights(post)  # (live, I)
                    li, lj = np.nonzero(Wt)
                    rows.append(live[li] * C + c)
                    cols.append(lj * C + c2)
                    vals.append(mass[live[li], o] * Wt[li, lj])
        r, cc, v = (np.concatenate(x) for x in (rows, cols, vals))
        mats.append(sp.csr_matrix((v, (r, cc)), shape=(I * C, I * C)))
    return mats


@lru_cache(maxsize=16)
def solve(campus: Campus, settings: PlannerSettings = PlannerSettings()) -> Solution:
    """Value iteration on the belief-grid POMDP of ``campus`` for every desire (cached)."""
    grid = BeliefGrid(campus.n_worlds, settings.grid)
    desires, ranks = settings.desire_grid()
    I, C, A = len(grid), campus.n_states, len(ACTIONS)
    P = _belief_transitions(campus, grid)
    goal = campus.goal_rewards(desires)  # (G, W, C)
    eat_reward = np.einsum("iw,gwc->gic", grid.points, goal)  # (G, I, C)
    cost = np.array([0.0] + [settings.move_cost] * (A - 1))
    G = len(desires)
    V = np.zeros((I * C, G))
    Q = np.empty((A, I * C, G))
    R = np.broadcast_to(-cost[:, None, None], (A, I * C, G)).copy()
    R[EAT] += eat_reward.reshape(G, I * C).T
    open_ = np.tile(campus.open_cells(), I)
    for _ in range(settings.iterations):
        for a in range(A):
            Q[a] = R[a] + settings.discount * (P[a] @ V)
        V = np.where(open_[:, None], Q.max(0), 0.0)
    Qg = Q.transpose(2, 1, 0).reshape(G, I, C, A)
    Qg[:, :, ~campus.open_cells()] = 0.0
    return Solution(campus, settings, grid, Qg, desires, ranks)


def brute_force_q(campus: Campus, settings: PlannerSettings, utilities, belief, cell: int) -> np.ndarray:
    """Q values at ``(belief, cell)`` by plain recursion over the same finite-horizon backup (the
    next belief's value interpolated on the grid): a check of :func:`solve` on tiny maps."""
    grid = BeliefGrid(campus.n_worlds, settings.grid)
    T, O = campus.transitions(), observation_table(campus)
    goal = campus.goal_rewards(np.asarray(utilities, float)[None])[0]
    cost = np.array([0.0] + [settings.move_cost] * (len(ACTIONS) - 1))

    @lru_cache(maxsize=None)
    def v(i: int, c: int, h: int) -> float:
        return 0.0 if h == 0 else max(q(tuple(grid.points[i]), c, h))

    def q(b, c, h):
        b = np.asarray(b)
        out = []
        for a in range(len(ACTIONS)):
            val = -cost[a] + (float(b @ goal[:, c]) if a == EAT else 0.0)
            for c2 in range(campus.n_states):
                for o in range(O.shape[2]):
                    joint = b * T[:, a, c, c2] * O[:, c2, o]
                    m = joint.sum()
                    if m > 0:
                        w = grid.weights(joint / m)[0]
                        val += settings.discount * m * sum(w[j] * v(j, c2, h - 1) for j in np.flatnonzero(w))
            out.append(val)
        return out

    return np.array(q(tuple(np.asarray(belief, float)), cell, settings.iterations))
