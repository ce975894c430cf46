"""The showing task as a gymnasium environment (:class:`ShowingEnv`).

Observation: the state index (``Discrete(width * height)``, ``s = y * width + x``). Action: an
index into :data:`~.grid.ACTIONS` (``Discrete(4)``); an action not offered at the state (a move
off the grid) is refused with an :class:`~ppl_publicself.errors.InputError`, since the task does
not offer it (``info["action_mask"]`` says which are offered). The reward is that of the tile
entered under the episode's rf; the episode terminates on entering the goal. ``render()`` with
``render_mode="rgb_array"`` gives a small image: one ``scale x scale`` block per tile, in the
tile's colour (whether it is dangerous is not shown, as in the task), the
goal yellow and the teacher a black square.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ...errors import InputError
from .grid import ACTIONS, Grid

__all__ = ["ShowingEnv", "TILE_RGB"]

#: the colour of each layout letter in :meth:`ShowingEnv.render`
TILE_RGB = {".": (255, 255, 255), "o": (255, 140, 0), "p": (128, 0, 160), "c": (0, 190, 230), "y": (255, 230, 0)}


class ShowingEnv(gym.Env):
    """One episode of the task on ``grid`` under the reward function ``rf`` (or one drawn at
    reset from the grid's rfs when ``rf`` is None; ``options={"rf": code}`` picks one)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, grid: Grid, rf: str | None = None, render_mode: str | None = None, scale: int = 8):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise InputError("render_mode", render_mode, "use None or 'rgb_array'")
        if rf is not None and rf not in grid.rfs:
            raise InputError("rf", rf, f"use one of {', '.join(grid.rfs)}")
        self.grid, self.fixed_rf, self.render_mode, self.scale = grid, rf, render_mode, int(scale)
        self.observation_space = spaces.Discrete(grid.n_states)
        self.action_space = spaces.Discrete(len(ACTIONS))
        self._next = grid.next_state
        self.rf, self.s = rf, grid.start_state

    def _info(self) -> dict:
        return {"rf": self.rf, "xy": self.grid.xy(self.s), "action_mask": (self._next[self.s] >= 0).astype(np.int8)}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        rf = (options or {}).get("rf", self.fixed_rf)
        if rf is None:
            rf = self.grid.rfs[int(self.np_random.integers(len(self.grid.rfs)))]
        elif rf not in self.grid.rfs:
            raise InputError("options.rf", rf, f"use one of {', '.join(self.grid.rfs)}")
        self.rf, self.s = rf, self.grid.start_state
        return self.s, self._info()

    def step(self, action):
        a = int(action)
        if self.s == self.grid.goal_state:
            raise InputError("action", a, "the episode has ended at the goal; call reset()")
        if not (0 <= a < len(ACTIONS)) or self._next[self.s, a] < 0:
            raise InputError("action", a, f"not offered at {self.grid.xy(self.s)}; see info['action_mask']")
        self.s = int(self._next[self.s, a])
        reward = float(self.grid.entry_reward(self.rf)[self.s])
        done = self.s == self.grid.goal_state
        return self.s, reward, done, False, self._info()

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        g, k = self.grid, self.scale
        img = np.zeros((g.height * k, g.width * k, 3), np.uint8)
        for s in range(g.n_states):
            x, y = g.xy(s)
            r0 = (g.height - 1 - y) * k
            img[r0:r0 + k, x * k:(x + 1) * k] = TILE_RGB[g.feature(x, y)]
        x, y = g.xy(self.s)
        r0, q = (g.height - 1 - y) * k, max(k // 4, 1)
        img[r0 + q:r0 + k - q, x * k + q:(x + 1) * k - q] = 0
        return img
