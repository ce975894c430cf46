"""An actor that acts to be understood: PublicSelf in the loop of the fruit field's actor.

At every step the :class:`LegibleActor` asks, for each of its five actions, what intention the
observer would attribute to it after that action: the posterior P(true intention) of the
PublicSelf model (the actor's model of the observer's inference, :func:`ppl_publicself.models.make`)
on the episode so far with that action appended, the next pose from the world's own
(deterministic) physics. It then draws its action from

    P(a) proportional to pi_base(a | what it sees) * exp(weight * P_true(history, a)),

a trade of the task (the base policy's own log-probabilities, ``pi_a`` or ``pi_p``) against being
read correctly, with ``weight`` the exchange rate. Only what the actor knows at step ``t`` enters:
its history, its own view and the model; the observer's judgment is never read (online and
causal). Where no action brings the actor into the observer's sight at ``t`` or ``t + 1`` the
observer cannot tell the actions apart, and the actor acts as its base policy does (with
``weight=0`` always: that rollout is the base policy's own, bit for bit, for the same seed).

This is the fruit-field counterpart of the showing teacher of Ho et al. (2016), whose utility adds
the observer's belief change (:mod:`ppl_publicself.worlds.showing`), with the observer's model
inverted exactly by enumeration instead of a value over belief states: the actor is myopic (one
action ahead), which is the documented approximation.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from .._checks import real
from ..errors import InputError
from ..world.config import FRUIT_KINDS
from .sampling import sample_action

__all__ = ["LegibleActor"]


class LegibleActor:
    """Acts by its base policy's log-probabilities plus ``weight`` times the observer-attributed
    P(true intention) each action would give (see the module doc).

    Parameters
    ----------
    base : actor policy with ``action_log_probs(observation, info) -> (5,)``
        The task policy (``pi_a`` for apples, ``pi_p`` for pears by default).
    intention : ``"apple"`` or ``"pear"``
        The actor's true intention, the one it wants read.
    weight : float >= 0
        Log-probability of the task traded per unit of attributed P(true intention) (0: the base policy).
    spec : ModelSpec, optional
        The model of the observer the actor inverts (default: deterministic PublicSelf, the paper's).
    engine : optional
        Its inference engine (default exact enumeration, ``draws=0``).
    greedy : bool
        Take the best action instead of drawing one.

    After a rollout, :attr:`trace` holds one record per step: ``t``, the candidates' attributed
    P(true) (``None`` where the observer could not tell the actions apart) and the action taken.
    """

    def __init__(self, base, intention: str = "apple", *, weight: float = 4.0, spec=None, engine=None,
                 greedy: bool = False, name: str | None = None):
        if intention not in FRUIT_KINDS:
            raise InputError("intention", intention, "use 'apple' or 'pear'")
        if not callable(getattr(base, "action_log_probs", None)):
            raise InputError("base", getattr(base, "name", base), "a legible actor needs a base policy that gives its "
                             "action log-probabilities (action_log_probs): pi_a, pi_p, pi_meta, heuristic, a .pt "
                             "checkpoint or a stable-baselines3 model with a distribution")
        self.base, self.intention = base, intention
        self.weight = real("weight", weight, "a finite number >= 0 (0: the base policy; larger: more legible)", lo=0.0)
        self.greedy = greedy
        self.name = name or f"legible({getattr(base, 'name', 'base')})"
        self._spec, self._engine = spec, engine
        self._scenario = self._config = None
        self.reset(None)

    # the rollout's hooks -------------------------------------------------------------
    def reset(self, seed: int | None = None) -> None:
        self.base.reset(seed)
        self._rng = np.random.default_rng(seed)
        self._actions: list[int] = []
        self.trace: list[dict] = []

    def start(self, scenario, config, target: str) -> None:
        """Called by :func:`~ppl_publicself.world.rollout` before the first step: the scenario and
        world the actor acts in (it replays its own history there to look one action ahead)."""
        if target != self.intention:
            raise InputError("target", target, f"this legible actor wants to be read as wanting {self.intention!r}; "
                             "roll it out with that target")
        self._scenario, self._config = scenario, config
        if self._spec is None or self._engine is None:
            from .. import inference, models

            self._spec = self._spec if self._spec is not None else models.make("publicself")
            self._engine = self._engine if self._engine is not None else inference.Enumeration(draws=0)

    def act(self, observation, info) -> int:
        logp = self.base.action_log_probs(observation, info)
        if logp is None:
            raise InputError("base", self.base.name, "this model gives no action distribution (value-based); a legible "
                             "actor needs one")
        logp = logp.reshape(-1).double()
        t = len(self._actions)
        p_true = self.attributed(t) if self.weight > 0 else [None] * 5
        gains = [p for p in p_true if p is not None]
        if len(gains) < 5 or max(gains) == min(gains):  # the observer cannot tell the actions apart
            score = logp
        else:
            score = torch.log_softmax(logp + self.weight * torch.tensor(p_true, dtype=torch.float64), -1)
        a = sample_action(score, self._rng, self.greedy)
        self.trace.append({"t": t, "p_true": p_true, "action": a})
        self._actions.append(a)
        return a

    # the look-ahead ------------------------------------------------------------------
    def attributed(self, t: int) -> list:
        """Per action, the observer-attributed P(true intention) after it at step ``t`` (``None``
        for every action when none of them is in the observer's sight at ``t`` or ``t + 1``)."""
        if self._scenario is None:
            raise InputError("start", None, "a legible actor runs inside a rollout (ppl_publicself.world.rollout), "
                             "which tells it the scenario")
        from .. import inference
        from ..world import replay

        spec, engine = self._spec, self._engine
        eps = [replay(self._scenario, self._actions + [a], self._config, target=self.intention, policy=self.name,
                      check_actions=False) for a in range(5)]
        if not any(e.steps[t]["observer_sees_actor"] or e.steps[-1]["observer_sees_actor"] for e in eps):
            return [None] * 5
        k = FRUIT_KINDS.index(self.intention)
        out = []
        for e in eps:
            p_apple = float(inference.infer(e, spec, engine).p_apple[-1])
            out.append(p_apple if k == 0 else 1.0 - p_apple)
        if not all(math.isfinite(p) for p in out):
            raise InputError("spec", spec, f"the observer model gave a non-finite P(true intention) at step {t}")
        return out
