"""What every actor policy needs to act: drawing an action from log-probabilities, and stacking
image strips as stable-baselines3's ``VecFrameStack`` does.

Shared by :mod:`~ppl_publicself.policies.actors` (the package's own actors) and
:mod:`~ppl_publicself.policies.sb3` (actors loaded from a stable-baselines3 model), so that
neither imports the other for them.
"""

from __future__ import annotations

import numpy as np
import torch

from ..errors import InputError

__all__ = ["sample_action", "FrameStack"]


def sample_action(logp: torch.Tensor, rng: np.random.Generator, greedy: bool) -> int:
    """An action index from the log-probabilities ``logp``: the most probable one if ``greedy``,
    else one drawn from ``rng`` (the probabilities renormalised in double precision)."""
    p = torch.exp(logp.double()).numpy()
    if greedy:
        return int(np.argmax(p))
    return int(rng.choice(len(p), p=p / p.sum()))


class FrameStack:
    """The last ``frames`` image strips as one vector of ``obs_dim`` values, oldest first, zeros
    before the episode starts: what stable-baselines3's ``VecFrameStack`` gives a policy."""

    def __init__(self, frames: int, obs_dim: int, name: str):
        self.frames, self.obs_dim, self.name = frames, obs_dim, name
        self.reset()

    def reset(self) -> None:
        self._stack: np.ndarray | None = None

    def push(self, observation, info) -> np.ndarray:
        """Add one observation (a new episode starts at ``info["t"] == 0``); the stacked vector."""
        obs = np.asarray(observation, dtype=np.float32).ravel()
        frame = obs.size
        if frame * self.frames != self.obs_dim:
            raise InputError("observation", obs.shape, f"{self.name} expects {self.obs_dim // self.frames} "
                             "values per frame; the world settings differ from those it was trained in")
        if self._stack is None or info.get("t", 1) == 0:
            self._stack = np.zeros(self.obs_dim, dtype=np.float32)
        self._stack = np.roll(self._stack, -frame)
        self._stack[-frame:] = obs
        return self._stack
