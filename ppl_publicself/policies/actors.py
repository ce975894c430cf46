"""Actor policies that drive rollouts: the shipped ``pi_a``/``pi_p`` (first-person images) and
``pi_meta``/``heuristic`` acting on the actor's own memory.

Each samples its action from its own seeded generator, so a rollout is fixed by its seed.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch

from .._checks import real
from ..errors import InputError
from ..world.config import FRUIT_KINDS, WorldConfig
from .base import get_actor_policy, register_actor_policy
from .likelihood import HeuristicLikelihood, MetaLikelihood, shipped_checkpoint
from .networks import load_checkpoint
from .sampling import FrameStack, sample_action
from .training import meta_features_from_info

__all__ = ["ImageActor", "BeliefActor", "FrameStack", "load_actor", "is_sb3_path"]


class ImageActor:
    """A policy on the first-person image strip with the last ``frame_stack`` frames stacked
    (oldest first, zeros before the episode starts, as in stable-baselines3's ``VecFrameStack``)."""

    def __init__(self, path: str | os.PathLike, name: str | None = None, greedy: bool = False):
        self.path = Path(path)
        self.net = load_checkpoint(self.path, role="actor")
        self.frame_stack = int(self.net.meta.get("frame_stack", 1))
        self.intention = self.net.meta.get("intention")
        self.name = name or self.path.stem
        self.greedy = greedy
        self._frames = FrameStack(self.frame_stack, self.net.obs_dim, self.name)
        self.reset(None)

    def reset(self, seed: int | None = None) -> None:
        self._rng = np.random.default_rng(seed)
        self._frames.reset()

    def action_log_probs(self, observation, info) -> torch.Tensor:
        """(5,) log-probabilities of the actions at this step (the frame joins the stack: call once per step)."""
        return self.net.log_probs(torch.from_numpy(self._frames.push(observation, info)))

    def act(self, observation, info) -> int:
        return sample_action(self.action_log_probs(observation, info), self._rng, self.greedy)


class BeliefActor:
    """Acts by sampling an action likelihood (``pi_meta`` or the heuristic) on ``phi`` of its own
    memory, with the likelihood's logits scaled by ``rationality``.

    ``p_detect`` below 1 makes the actor the probabilistic model's story of itself: a fruit in its
    view that it does not know yet is noticed with chance ``p_detect`` at each step (from its own
    seeded generator), and it acts on the fruits it has noticed. With 1 (the default) it knows
    every fruit it has seen (the environment's ``memory``). For simulation studies, e.g. fitting
    ``p_detect`` (:func:`ppl_publicself.models.fit`)."""

    def __init__(self, likelihood, intention: str = "apple", config: WorldConfig | None = None,
                 name: str | None = None, rationality: float = 1.0, greedy: bool = False, p_detect: float = 1.0):
        if intention not in FRUIT_KINDS:
            raise InputError("intention", intention, "use 'apple' or 'pear'")
        self.likelihood = likelihood
        self.intention = intention
        self.config = config or WorldConfig()
        self.name = name or getattr(likelihood, "name", "belief_actor")
        self.rationality = real("rationality", rationality, "a finite number >= 0 (0: uniform actions, larger: "
                                "greedier)", lo=0.0)
        self.greedy = greedy
        self.p_detect = real("p_detect", p_detect, "a probability in [0, 1] of noticing a fruit in view at a step",
                             lo=0.0, hi=1.0)
        self.reset(None)

    def reset(self, seed: int | None = None) -> None:
        self._rng = np.random.default_rng(seed)
        self._known = None

    def action_log_probs(self, observation, info) -> torch.Tensor:
        """(5,) log-probabilities of the actions at this step (with ``p_detect < 1`` the noticing is
        drawn here: call once per step)."""
        if self.p_detect < 1.0:
            sees = np.asarray(info["actor_sees"], bool)
            if self._known is None or int(info.get("t", 1)) == 0:
                self._known = np.zeros(len(sees), bool)
            self._known |= sees & (self._rng.random(len(sees)) < self.p_detect)
            info = {**info, "memory": self._known.copy()}
        f = meta_features_from_info(info, FRUIT_KINDS.index(self.intention), self.config)
        return self.likelihood(torch.from_numpy(f), self.rationality)

    def act(self, observation, info) -> int:
        return sample_action(self.action_log_probs(observation, info), self._rng, self.greedy)


def is_sb3_path(spec) -> bool:
    """Whether ``spec`` names a stable-baselines3 model file (``.zip``) rather than a policy name or ``.pt``."""
    return str(spec).lower().endswith(".zip")


def load_actor(spec: str, *, target: str | None = None, config: WorldConfig | None = None):
    """An actor policy by name (``pi_a``, ``pi_p``, ``pi_meta``, ``heuristic``, ``random``), a
    ``.pt`` checkpoint path, or a stable-baselines3 ``.zip`` model trained on this package's
    environment (:class:`~ppl_publicself.policies.sb3.SB3Actor`; a ``.zip`` is trusted code, like
    any pickle). ``target`` sets the intention of ``pi_meta``/``heuristic``/belief-feature models
    (default apple)."""
    if is_sb3_path(spec):
        from .sb3 import SB3Actor

        return SB3Actor(spec, target=target or "apple", config=config)
    if str(spec).endswith(".pt"):
        net = load_checkpoint(spec)
        if net.meta.get("role") == "meta":
            return BeliefActor(MetaLikelihood(spec), target or "apple", config, name=Path(spec).stem)
        return ImageActor(spec)
    return get_actor_policy(spec, target=target, config=config)


def default_target(spec: str) -> str:
    """The target a policy is for: pear for ``pi_p`` (or a pear actor checkpoint), apple otherwise
    (a stable-baselines3 ``.zip`` does not record the target it was trained for: give ``--target``)."""
    if spec == "pi_p":
        return "pear"
    if str(spec).endswith(".pt") and Path(spec).is_file():
        intention = load_checkpoint(spec).meta.get("intention")
        return intention or "apple"
    return "apple"


for _name in ("pi_a", "pi_p"):
    register_actor_policy(_name, lambda target=None, config=None, _n=_name: ImageActor(shipped_checkpoint(_n), name=_n))
register_actor_policy("pi_meta", lambda target=None, config=None: BeliefActor(MetaLikelihood(), target or "apple", config,
                                                                              name="pi_meta"))
register_actor_policy("heuristic", lambda target=None, config=None: BeliefActor(HeuristicLikelihood(), target or "apple",
                                                                                config, name="heuristic"))


def _legible(target=None, config=None):
    from .legible import LegibleActor

    target = target or "apple"
    base = "pi_a" if target == "apple" else "pi_p"
    return LegibleActor(ImageActor(shipped_checkpoint(base), name=base), target, name=f"legible_{base}")


register_actor_policy("legible", _legible)
