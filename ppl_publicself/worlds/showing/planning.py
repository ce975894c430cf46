"""The *doing* actor of the showing task: value iteration and a Boltzmann-rational policy.

``Q[r, s, a]`` is the discounted return of taking action ``a`` at state ``s`` and acting
optimally after, under reward function ``r`` (one of the grid's rfs): the reward of the tile
entered plus ``discount x V(next)``, ``V(goal) = 0`` (the goal is absorbing and ends the
episode). Actions not offered (off the grid) have ``Q = -inf``. The doing actor chooses
``P(a | s, rf) ∝ exp(beta Q(s, a))``; the authors' "softmax temperature 0.08" is ``beta = 12.5``.

:func:`brute_force_q` computes the same quantity by plain recursion over every path to a depth
(no tables, no value sharing): the check of :func:`value_iteration` on tiny grids.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...errors import InputError
from .grid import ACTIONS, Grid

__all__ = ["value_iteration", "boltzmann", "DoingActor", "brute_force_q", "TEMP_008_BETA"]

#: the rationality of the authors' doing model (softmax temperature 0.08)
TEMP_008_BETA = 1.0 / 0.08


def _check_beta(beta) -> float:
    ok = isinstance(beta, (int, float, np.floating)) and not isinstance(beta, bool) and math.isfinite(beta) \
        and beta >= 0
    if not ok:
        raise InputError("beta", beta, "use a finite rationality >= 0")
    return float(beta)


def value_iteration(grid: Grid, rfs=None, *, iterations: int | None = None, tol: float = 1e-12,
                    max_iterations: int = 100_000) -> np.ndarray:
    """``Q[r, s, a]`` for every rf of ``rfs`` (default: the grid's), by value iteration from
    ``V = 0``: until the largest change is below ``tol``, or exactly ``iterations`` sweeps (the
    depth-``iterations`` optimum, what :func:`brute_force_q` computes)."""
    rfs = grid.rfs if rfs is None else tuple(rfs)
    nxt = grid.next_state
    ok = nxt >= 0
    safe_nxt = np.where(ok, nxt, 0)
    R = np.stack([grid.entry_reward(rf) for rf in rfs])  # (R, S)
    gamma = grid.rewards.discount
    goal = grid.goal_state
    if iterations is not None and not (isinstance(iterations, int) and iterations >= 1):
        raise InputError("iterations", iterations, "use a whole number >= 1 of sweeps, or None (until converged)")
    V = np.zeros(R.shape)
    for _ in range(max_iterations if iterations is None else iterations):
        Q = np.where(ok[None], R[:, safe_nxt] + gamma * V[:, safe_nxt], -np.inf)
        V_new = Q.max(-1)
        V_new[:, goal] = 0.0
        delta = np.abs(V_new - V).max()
        V = V_new
        if iterations is None and delta < tol:
            break
    else:
        if iterations is None:
            raise InputError("max_iterations", max_iterations, f"value iteration did not converge to {tol}")
    return Q


def boltzmann(Q: np.ndarray, beta: float) -> np.ndarray:
    """``log P(a | s)`` ∝ ``beta Q(s, a)`` over the offered actions (``-inf`` elsewhere; a
    state with no action, the goal, gets ``-inf`` everywhere)."""
    beta = _check_beta(beta)
    x = np.where(np.isfinite(Q), beta * np.where(np.isfinite(Q), Q, 0.0), -np.inf)
    m = np.max(x, -1, keepdims=True)
    m = np.where(np.isfinite(m), m, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.log(np.exp(x - m).sum(-1, keepdims=True))
        return np.where(np.isfinite(x), x - m - z, -np.inf)


@dataclass
class DoingActor:
    """The doing actor of a grid: ``Q`` (R, S, A) from :func:`value_iteration` (computed once)
    and its Boltzmann policy at any ``beta``."""

    grid: Grid
    Q: np.ndarray | None = None

    def __post_init__(self):
        if self.Q is None:
            self.Q = value_iteration(self.grid)

    def log_policy(self, beta: float) -> np.ndarray:
        """(R, S, A) ``log P(a | s, rf)`` at rationality ``beta``."""
        return boltzmann(self.Q, beta)

    def log_likelihood(self, rf: str, states, actions, beta: float) -> float:
        """``log P(actions | states, rf)``: the sum of the doing actor's log-probabilities of a
        demonstration's actions (states as indices, actions as letters)."""
        lp = self.log_policy(beta)[self.grid.rfs.index(rf)]
        return float(sum(lp[s, ACTIONS.index(a)] for s, a in zip(states, actions)))


def brute_force_q(grid: Grid, rf: str, s: int, depth: int) -> np.ndarray:
    """(A,) the best discounted return of each action at ``s`` over the next ``depth`` moves,
    by plain recursion over every path (``-inf`` for the actions not offered)."""
    r = grid.entry_reward(rf)
    gamma = grid.rewards.discount

    def best(state: int, d: int) -> float:
        if d == 0 or state == grid.goal_state:
            return 0.0
        return max(r[n] + gamma * best(n, d - 1) for n in (grid.step(state, a) for a in grid.actions(state)))

    out = np.full(len(ACTIONS), -np.inf)
    for a in grid.actions(s):
        n = grid.step(s, a)
        out[ACTIONS.index(a)] = r[n] + gamma * best(n, depth - 1)
    return out
