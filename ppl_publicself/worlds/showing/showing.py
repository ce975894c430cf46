"""The *showing* actor: it acts for the task and for what a naive observer will believe.

The actor knows the true reward function ``rf*`` and is watched by the naive observer of
:mod:`.observer` (which assumes a *doing* teacher at rationality ``observer_beta``). Its
utility for a move ``a`` from ``s`` with the observer's belief ``b`` is

    task reward of the tile entered + lam x change of the observer's belief in rf*,

the change being ``b'(rf*) - b(rf*)`` (``change="linear"``, as Ho et al. 2016) or
``log b'(rf*) - log b(rf*)`` (``change="log"``), ``b'`` the observer's posterior after seeing
``a``. It plans in the *observer-belief MDP* with states ``(s, b)``, discount ``discount``,
and acts by ``P(a | s, b) ∝ exp(beta Q(s, b, a))``.

**How exactly.** The observer's belief after a path prefix depends on the prefix only through
the product of the doing actor's action probabilities per rf, so ``b`` is carried exactly (in
log space). The belief MDP has infinitely many reachable beliefs, so :class:`ShowingActor`
solves it by exact lookahead to a ``horizon`` ``H``: every path of ``H`` moves is searched (equal
``(state, belief, depth)`` nodes are computed once: beliefs equal to ``1e-9`` in log space are one
node), and beyond ``H`` the actor is valued by the task alone (the doing value ``V(s)`` under
``discount``, no more belief reward). That is the one approximation. With ``change="linear"``,
the discounted sum of later belief changes lies in ``[-b_H(rf*), 1 - b_H(rf*)]`` times ``lam``
(it telescopes into a convex mix of beliefs minus ``b_H``), and the task value with them is at
most the doing value, so ``|Q_H - Q| <= lam x discount**H`` (:meth:`ShowingActor.error_bound`);
with ``lam = 0`` the search is exact at any horizon (it is the doing actor). On a grid of two
rfs the belief is one log-odds, and :func:`discretised_q` solves the belief MDP with no horizon
(value iteration over a fine log-odds grid); the tests hold the horizon-``H`` search against it
on a 3 x 3 grid.

:func:`sophisticated_observer` inverts the showing actor as the naive observer inverts the doing
one: the same :class:`~.observer.ObserverModel`, run by the same engine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ...errors import InputError
from .grid import ACTIONS, Grid
from .observer import ObserverModel
from .planning import DoingActor, boltzmann, value_iteration

__all__ = ["ShowingSettings", "ShowingActor", "sophisticated_observer", "naive_beliefs", "discretised_q"]


@dataclass(frozen=True)
class ShowingSettings:
    """The showing actor's parameters (see the module's docstring)."""

    lam: float = 50.0
    beta: float = 1.0
    observer_beta: float = 1.0 / 3.0
    discount: float = 0.9
    horizon: int = 6
    change: str = "linear"

    def __post_init__(self):
        for name in ("lam", "beta", "observer_beta"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v >= 0):
                raise InputError(name, v, "use a finite number >= 0")
        if not (isinstance(self.discount, (int, float)) and 0 <= self.discount < 1):
            raise InputError("discount", self.discount, "use a discount in [0, 1)")
        if not (isinstance(self.horizon, int) and self.horizon >= 1):
            raise InputError("horizon", self.horizon, "use a whole number >= 1 of moves to search")
        if self.change not in ("linear", "log"):
            raise InputError("change", self.change, "use 'linear' (b' - b) or 'log' (log b' - log b)")


def _normalise(logb: np.ndarray) -> np.ndarray:
    m = logb.max()
    return logb - (m + math.log(np.exp(logb - m).sum()))


@dataclass
class ShowingActor:
    """The showing actor on ``grid`` with ``settings``: ``q(rf, s, logb)`` its action values
    (``-inf`` where not offered), ``log_policy(rf, s, logb)`` its Boltzmann policy. The search
    results are kept per rf (a memo of ``(state, belief, depth)`` nodes) and reused."""

    grid: Grid
    settings: ShowingSettings = field(default_factory=ShowingSettings)

    def __post_init__(self):
        st, g = self.settings, self.grid
        self.observer = DoingActor(g)
        self.obs_logpol = self.observer.log_policy(st.observer_beta)  # (R, S, A) the observer's model
        leaf = replace(g, rewards=replace(g.rewards, discount=st.discount))
        self.V = value_iteration(leaf).max(-1)  # (R, S) the task value under the actor's discount
        self.V[:, g.goal_state] = 0.0
        self.R = np.stack([g.entry_reward(rf) for rf in g.rfs])
        self.next = g.next_state
        self.prior = np.full(len(g.rfs), -math.log(len(g.rfs)))
        self._memo: dict = {}
        # the search's constants, looked up once: per state, the offered actions, their next
        # states, and the observer's log policy of each as (actions, R) rows
        self._goal = int(g.goal_state)
        obs_t = np.ascontiguousarray(self.obs_logpol.transpose(1, 2, 0))  # (S, A, R)
        self._moves = []
        for s in range(self.next.shape[0]):
            acts = np.flatnonzero(self.next[s] >= 0)
            self._moves.append((acts.tolist(), [int(x) for x in self.next[s, acts]], np.ascontiguousarray(obs_t[s, acts])))
        self._Vl, self._Rl = self.V.tolist(), self.R.tolist()  # as Python floats: the same doubles, faster to index
        self._none = np.full(len(ACTIONS), -np.inf)
        self._linear = self.settings.change == "linear"

    def error_bound(self) -> float:
        """The bound on ``|Q_H - Q|`` of the horizon (``change="linear"`` only; ``inf`` otherwise)."""
        st = self.settings
        return st.lam * st.discount ** st.horizon if st.change == "linear" or st.lam == 0 else math.inf

    def update(self, logb: np.ndarray, s: int, a: int) -> np.ndarray:
        """The naive observer's log belief after seeing action ``a`` at ``s``."""
        return _normalise(logb + self.obs_logpol[:, s, a])

    def _q(self, r: int, s: int, logb: np.ndarray, depth: int) -> np.ndarray:
        """(A,) the values of ``depth`` searched moves from ``(s, b)`` under rf ``r``, then the task
        value (0 at the goal), memoised per ``(r, s, depth, b rounded to 1e-9)``."""
        key = (r, s, depth, logb.round(9).tobytes())
        hit = self._memo.get(key)
        if hit is not None:
            return hit
        st = self.settings
        q = self._none.copy()
        acts, nexts, cols = self._moves[s]
        if acts:
            # every offered action's belief update at once: the same arithmetic as update() row by
            # row; then, per action, the next move's value (the same doubles, in the same order)
            v = logb + cols  # (k, R)
            m = v.max(1)
            sums = np.exp(v - m[:, None]).sum(1)
            logb2 = v - np.array([mi + math.log(x) for mi, x in zip(m, sums)])[:, None]
            col = logb2[:, r].tolist()
            linear = self._linear
            here = math.exp(logb[r]) if linear else float(logb[r])
            lam, disc, goal, Rr, Vr = st.lam, st.discount, self._goal, self._Rl[r], self._Vl[r]
            for i, (a, s2) in enumerate(zip(acts, nexts)):
                gain = math.exp(col[i]) - here if linear else col[i] - here
                if s2 == goal:
                    val = 0.0
                elif depth == 1:
                    val = Vr[s2]
                else:
                    val = float(self._q(r, s2, logb2[i], depth - 1).max())
                q[a] = Rr[s2] + lam * gain + disc * val
        self._memo[key] = q
        return q

    def q(self, rf: str, s: int, logb: np.ndarray | None = None, horizon: int | None = None) -> np.ndarray:
        """(A,) ``Q(s, b, a)`` under the true ``rf`` (``logb`` the observer's log belief over the
        grid's rfs, default its uniform prior), searched ``horizon`` moves deep (default the
        settings')."""
        logb = self.prior if logb is None else _normalise(np.asarray(logb, float))
        H = self.settings.horizon if horizon is None else int(horizon)
        return self._q(self.grid.rfs.index(rf), int(s), logb, H)

    def log_policy(self, rf: str, s: int, logb: np.ndarray | None = None) -> np.ndarray:
        """(A,) ``log P(a | s, b, rf)`` of the showing actor."""
        return boltzmann(self.q(rf, s, logb)[None], self.settings.beta)[0]


def naive_beliefs(actor: ShowingActor, states, actions) -> list[np.ndarray]:
    """The naive observer's log beliefs before each action of a path (the prior first)."""
    out, logb = [], actor.prior
    for s, a in zip(states, actions):
        out.append(logb)
        logb = actor.update(logb, s, a)
    return out


def sophisticated_observer(actor: ShowingActor, demo) -> ObserverModel:
    """The sophisticated observer of ``demo``: it assumes a *showing* teacher (``actor``) and
    inverts it: ``P[t, r, a]`` = the showing policy under rf ``r`` at the demonstration's state
    and the naive observer's belief there (the same for every ``r``: it depends on the path)."""
    g = actor.grid
    states, actions = demo.state_indices(g), demo.action_indices()
    table = np.stack([np.stack([actor.log_policy(rf, s, lb) for rf in g.rfs])
                      for s, lb in zip(states, naive_beliefs(actor, states, actions))])
    return ObserverModel(table, actions, g.safe_table, g.rfs, name="showing/sophisticated")


def discretised_q(actor: ShowingActor, rf: str, *, bins: int = 4001, span: float = 30.0, tol: float = 1e-10,
                  max_iterations: int = 10_000) -> tuple[np.ndarray, np.ndarray]:
    """The showing actor's ``Q[s, i, a]`` for a grid of **two** rfs, by value iteration over
    ``(state, belief)`` with the belief discretised: the observer's log-odds ``l = log b(rf_0) -
    log b(rf_1)`` on ``bins`` equal steps over ``[-span, span]`` (linear interpolation between
    them, clamped at the ends), until the values change less than ``tol``. Returns ``Q`` and
    the log-odds grid. The reference solve of the belief MDP on small problems (it converges as
    ``bins`` grows; no horizon)."""
    g, st = actor.grid, actor.settings
    if len(g.rfs) != 2:
        raise InputError("grid.rfs", g.rfs, "the discretised solve takes a grid of two rfs")
    r = g.rfs.index(rf)
    ls = np.linspace(-span, span, bins)
    sign = 1.0 if r == 0 else -1.0
    b_true = 1.0 / (1.0 + np.exp(-sign * ls))  # (B,)
    nxt, ok = np.where(actor.next >= 0, actor.next, 0), actor.next >= 0
    with np.errstate(invalid="ignore"):  # -inf - -inf where a move is not offered
        d = np.where(ok, actor.obs_logpol[0] - actor.obs_logpol[1], 0.0)  # (S, A) the log-odds step of each move
    l2 = ls[None, :, None] + d[:, None, :]  # (S, B, A)
    b2 = 1.0 / (1.0 + np.exp(-sign * l2))
    gain = b2 - b_true[None, :, None] if st.change == "linear" else np.log(b2) - np.log(b_true)[None, :, None]
    base = actor.R[r][nxt][:, None, :] + st.lam * gain  # (S, B, A)
    goal = g.goal_state
    V = np.zeros((g.n_states, bins))
    for _ in range(max_iterations):
        cont = np.stack([[np.interp(l2[s, :, a], ls, V[nxt[s, a]]) for a in range(len(ACTIONS))]
                         for s in range(g.n_states)]).transpose(0, 2, 1)  # (S, B, A)
        Q = np.where(ok[:, None, :], base + st.discount * cont, -np.inf)
        V2 = Q.max(-1)
        V2[goal] = 0.0
        delta = np.abs(V2 - V).max()
        V = V2
        if delta < tol:
            return Q, ls
    raise InputError("max_iterations", max_iterations, f"the discretised solve did not converge to {tol}")
