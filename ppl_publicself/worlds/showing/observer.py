"""Observers of a demonstration: which reward function is the teacher acting under?

The generative story, as a model the package's engines run
(:class:`~ppl_publicself.inference.interface.SequentialModel`):

* ``rf`` ~ uniform over the grid's reward functions (the hypothesis, enumerated at dim -2);
* at every step ``t`` of the demonstration the teacher, at the observed state ``s_t``, takes
  ``action_t`` ~ P(a | s_t, rf, history), observed.

The states are not random (moves are deterministic and observed), so each step is one observed
action, and the posterior after step ``t`` is ``P(rf | actions 0..t) ∝ prior(rf) prod_k
P(a_k | s_k, rf, ...)``. What the observer assumes of the teacher is a table ``log P[t, r, a]``
of the action probabilities at the demonstration's states:

* the **naive** observer (:func:`naive_observer`) assumes a *doing* teacher:
  ``P(a | s, rf)`` the Boltzmann policy of :class:`~.planning.DoingActor` at ``beta``;
* the **sophisticated** observer takes the table of a showing actor instead (which depends on
  the history through the naive observer's belief; see :mod:`.showing`).

:class:`ShowingPosterior` holds, per step, ``P(rf | demo so far)`` and ``P(colour safe)`` for the
three colours. :func:`~ppl_publicself.worlds.showing.infer.observe` runs
:class:`~ppl_publicself.inference.Enumeration` on the model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import InputError
from .grid import ACTIONS, Grid
from .planning import DoingActor

__all__ = ["ShowingPosterior", "ObserverModel", "naive_observer", "action_table"]


@dataclass
class ShowingPosterior:
    """What an observer infers along one demonstration, one row per observed action ``t``
    (after it): ``p_rf[t]`` the posterior over ``rfs`` given actions ``0..t``, ``p_safe[t]``
    P(colour safe) for orange, purple, cyan, ``log_evidence[t]`` the log probability of actions
    ``0..t``."""

    name: str
    rfs: tuple[str, ...]
    p_rf: np.ndarray
    p_safe: np.ndarray
    log_evidence: np.ndarray

    @property
    def final(self) -> dict[str, np.ndarray]:
        """The last row: ``p_rf`` and ``p_safe`` after the whole demonstration."""
        return {"p_rf": self.p_rf[-1], "p_safe": self.p_safe[-1]}

    def p_true(self, rf: str) -> np.ndarray:
        """(T,) the posterior on ``rf`` after every step."""
        return self.p_rf[:, self.rfs.index(rf)]


def action_table(log_policy: np.ndarray, states) -> np.ndarray:
    """``(T, R, A)`` the log-probabilities a Markov teacher's policy ``log_policy`` (R, S, A)
    gives at the demonstration's ``states`` (indices)."""
    return np.stack([log_policy[:, s, :] for s in states])


class ObserverModel:
    """An observer conditioned on one demonstration (``actions`` as indices into
    :data:`~.grid.ACTIONS`), given the teacher's action log-probabilities ``table[t, r, a]`` at
    its states; ``safe`` (R, 3) says which colours each hypothesis calls safe."""

    #: see :class:`ppl_publicself.inference.interface.SequentialModel`
    hypothesis_site = "rf"
    state_event_dims = {"t": 0}

    def __init__(self, table: np.ndarray, actions, safe: np.ndarray, rfs, *, name: str = "showing/naive",
                 prior: np.ndarray | None = None):
        import torch

        table = np.asarray(table, float)
        actions = tuple(int(a) for a in actions)
        if table.ndim != 3 or table.shape[0] != len(actions) or table.shape[2] != len(ACTIONS) or not actions:
            raise InputError("table", table.shape, f"use (T, R, {len(ACTIONS)}) log-probabilities for T >= 1 actions "
                             f"(T = {len(actions)} here)")
        R = table.shape[1]
        for t, a in enumerate(actions):
            if not np.isfinite(table[t, :, a]).any():
                raise InputError(f"actions[{t}]", ACTIONS[a], "no hypothesis offers this action at this state")
        self.actions, self.rfs, self.safe = actions, tuple(rfs), np.asarray(safe, bool)
        self.name = name
        self.prior = np.full(R, 1.0 / R) if prior is None else np.asarray(prior, float)
        self._table = torch.as_tensor(table, dtype=torch.float64)
        self._prior = torch.as_tensor(self.prior, dtype=torch.float64)

    # ------------------------------------------------------------------ the engines' protocol
    @property
    def n_steps(self) -> int:
        return len(self.actions)

    @property
    def n_hypotheses(self) -> int:
        return len(self.rfs)

    @property
    def hypothesis_group(self):
        import torch

        return torch.arange(self.n_hypotheses)  # the answer is the rf itself

    def init(self, state: dict, num_particles: int) -> None:
        """``rf`` ~ the prior over the reward functions (the enumerated hypothesis)."""
        import pyro
        import pyro.distributions as dist
        import torch

        state["rf"] = pyro.sample("rf", dist.Categorical(self._prior), infer={"enumerate": "parallel"})
        state["t"] = torch.zeros(num_particles, dtype=torch.long)

    def substeps(self, t: int) -> list:
        """One piece per step: the observed ``action_t``."""
        from ...models.steps import Substep

        return [Substep(f"action_{t}", lambda state: self._act(state, t))]

    def _act(self, state: dict, t: int) -> None:
        """``action_t`` ~ Categorical(logits = log P[t, rf]), observed."""
        import pyro
        import pyro.distributions as dist
        import torch

        n = state["t"].shape[-1]
        logits = self._table[t][state["rf"]] + torch.zeros(n, 1, dtype=torch.float64)  # (R, N, A) enumerated
        with pyro.plate("particles", n, dim=-1):
            pyro.sample(f"action_{t}", dist.Categorical(logits=logits), obs=torch.tensor(self.actions[t]))
        state["t"] = state["t"] + 1

    def summaries(self, state: dict, t: int) -> dict:
        """None beyond the posterior over the rfs (P(safe) follows from it)."""
        return {}

    def observation(self, t: int) -> tuple[str, str]:
        return f"actions[{t}]", ACTIONS[self.actions[t]]

    def posterior(self, engine, rec: dict, draws: dict) -> ShowingPosterior:
        """The engines' records as a :class:`ShowingPosterior`."""
        import torch

        p = torch.stack(rec["p_hypothesis"]).numpy()
        return ShowingPosterior(self.name, self.rfs, p, p @ self.safe.astype(float), np.array(rec["log_evidence"]))


def naive_observer(grid: Grid, demo, beta: float, actor: DoingActor | None = None, **kw) -> ObserverModel:
    """The naive observer of ``demo`` (a :class:`~.data.Demonstration`): it assumes a doing
    teacher at rationality ``beta`` (``actor``'s Q, computed once and reused across demos)."""
    actor = DoingActor(grid) if actor is None else actor
    table = action_table(actor.log_policy(beta), demo.state_indices(grid))
    return ObserverModel(table, demo.action_indices(), grid.safe_table, grid.rfs, name="showing/naive", **kw)
