"""The colour grid of Ho et al.'s (2016) "showing vs doing" task: tiles, moves and rewards.

A :class:`Grid` is a rectangle of tiles, each white (``.``), one of three colours (``o``
orange, ``p`` purple, ``c`` cyan, which the learner files call "blue") or the goal (``y``).
States are the tiles, indexed ``s = y * width + x`` with ``x`` the column from the left and
``y`` the row from the **bottom** (as in the original's ``(x, y)``); the layout strings are
given top row first, so string ``k`` is row ``y = height - 1 - k``. Moves are deterministic:
``^`` north (``y + 1``), ``v`` south, ``>`` east (``x + 1``), ``<`` west; moves off the grid are
not offered (no wall bumps, no wait). The goal is absorbing: no move is offered there, and an
episode ends on entering it.

A *reward function* (``rf``) is a three-letter code for (orange, purple, cyan), ``o`` = safe,
``x`` = dangerous (``xoo``: orange dangerous, the others safe); :data:`RF_CODES` lists the 8
in the original's order. The reward is paid on *entering* a tile: a safe colour 0, a dangerous
one -10, white 0, the goal +50; the discount is 0.99 (the values of the authors' model code,
``task.py``; the points shown to participants are not known).

:meth:`Grid.from_json` rebuilds the task's grid from the data's ``grids.json`` (read from the
user's copy, never shipped); :meth:`Grid.from_layout` builds any grid (small ones for tests).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from itertools import product
from pathlib import Path

import numpy as np

from ...errors import InputError

__all__ = ["ACTIONS", "MOVES", "COLOURS", "COLOUR_CODES", "RF_CODES", "Rewards", "Grid", "rf_safe"]

#: the actions, in the order of every table's last axis
ACTIONS = ("^", "v", ">", "<")
#: (dx, dy) of every action
MOVES = {"^": (0, 1), "v": (0, -1), ">": (1, 0), "<": (-1, 0)}
#: the three colours an rf code speaks of, in its order
COLOURS = ("orange", "purple", "cyan")
#: the layout's letter of each colour
COLOUR_CODES = ("o", "p", "c")
#: the 8 reward functions, in the original's order (task.py ``mdp_codes``)
RF_CODES = tuple("".join(c) for c in product("ox", repeat=3))
_FEATURES = {".", "o", "p", "c", "y"}


def rf_safe(rf: str) -> tuple[bool, bool, bool]:
    """Whether each colour (orange, purple, cyan) is safe under the rf code ``rf``."""
    if not (isinstance(rf, str) and len(rf) == 3 and set(rf) <= {"o", "x"}):
        raise InputError("rf", rf, "use a 3-letter code of o (safe) and x (dangerous) for orange, purple, cyan")
    return tuple(ch == "o" for ch in rf)


@dataclass(frozen=True)
class Rewards:
    """The reward on entering a tile, by its kind, and the discount."""

    safe: float = 0.0
    dangerous: float = -10.0
    white: float = 0.0
    goal: float = 50.0
    discount: float = 0.99


@dataclass(frozen=True)
class Grid:
    """A grid world of the task: ``layout`` (strings, top row first), ``start`` and ``goal``
    as ``(x, y)``, the ``rewards`` and the reward functions ``rfs`` it offers."""

    layout: tuple[str, ...]
    start: tuple[int, int]
    goal: tuple[int, int]
    rewards: Rewards = field(default_factory=Rewards)
    rfs: tuple[str, ...] = RF_CODES

    def __post_init__(self):
        widths = {len(r) for r in self.layout}
        if not self.layout or len(widths) != 1:
            raise InputError("layout", self.layout, "use one or more strings of equal length")
        bad = set("".join(self.layout)) - _FEATURES
        if bad:
            raise InputError("layout", self.layout, f"unknown tile letters {sorted(bad)}; use . o p c y")
        for name in ("start", "goal"):
            x, y = getattr(self, name)
            if not (0 <= x < self.width and 0 <= y < self.height):
                raise InputError(name, (x, y), f"use a tile of the {self.width} x {self.height} grid")
        if self.start == self.goal:
            raise InputError("start", self.start, "the start cannot be the goal")
        for rf in self.rfs:
            rf_safe(rf)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_layout(cls, layout, start, goal, **kw) -> "Grid":
        """A grid from its layout strings (top row first)."""
        return cls(tuple(layout), tuple(start), tuple(goal), **kw)

    @classmethod
    def from_json(cls, path) -> "Grid":
        """The task's grid from the data's ``grids.json`` (layout, start, goal, rewards, rfs)."""
        p = Path(os.fspath(path))
        if p.is_dir():
            p = p / "grids.json"
        if not p.is_file():
            raise InputError("--data", str(p), "no grids.json there; point --data at the ho2016 data folder")
        try:
            d = json.loads(p.read_text())
        except json.JSONDecodeError as e:
            raise InputError("grids.json", str(p), f"not valid JSON ({e})") from None
        for key in ("width", "height", "layout_top_to_bottom", "start", "goal", "model_rewards_from_task_py", "rfs"):
            if key not in d:
                raise InputError("grids.json", key, "this key is missing; use the ho2016 data's grids.json")
        r = d["model_rewards_from_task_py"]
        rewards = Rewards(float(r["safe_colour"]), float(r["dangerous_colour"]), float(r["white"]),
                          float(r["goal"]), float(r["ground_discount"]))
        grid = cls(tuple(d["layout_top_to_bottom"]), tuple(d["start"]), tuple(d["goal"]), rewards,
                   tuple(k for k in RF_CODES if k in d["rfs"]))
        if (grid.width, grid.height) != (d["width"], d["height"]):
            raise InputError("grids.json.width", (d["width"], d["height"]), "the layout's size differs")
        for code, spec in d["rfs"].items():
            rf_safe(code)
            safe = {c for c, s in zip(COLOURS, rf_safe(code)) if s}
            if set(spec.get("safe_colours", safe)) != safe:
                raise InputError(f"grids.json.rfs.{code}.safe_colours", spec["safe_colours"],
                                 f"the code {code} says {sorted(safe)}")
        return grid

    # ------------------------------------------------------------------ tiles and states
    @property
    def width(self) -> int:
        return len(self.layout[0])

    @property
    def height(self) -> int:
        return len(self.layout)

    @property
    def n_states(self) -> int:
        return self.width * self.height

    def state(self, x: int, y: int) -> int:
        """The state index of tile ``(x, y)``."""
        if not (0 <= x < self.width and 0 <= y < self.height):
            raise InputError("state", (x, y), f"use a tile of the {self.width} x {self.height} grid")
        return int(y) * self.width + int(x)

    def xy(self, s: int) -> tuple[int, int]:
        """The tile ``(x, y)`` of state ``s``."""
        return int(s) % self.width, int(s) // self.width

    def feature(self, x: int, y: int) -> str:
        """The layout letter of tile ``(x, y)`` (``.``, ``o``, ``p``, ``c`` or ``y``)."""
        return self.layout[self.height - 1 - y][x]

    @property
    def features(self) -> np.ndarray:
        """(S,) the layout letter of every state."""
        return np.array([self.feature(*self.xy(s)) for s in range(self.n_states)])

    @property
    def colour_index(self) -> np.ndarray:
        """(S,) the colour of every state as an index into :data:`COLOURS`, or -1 (white, goal)."""
        return np.array([COLOUR_CODES.index(f) if f in COLOUR_CODES else -1 for f in self.features])

    @property
    def start_state(self) -> int:
        return self.state(*self.start)

    @property
    def goal_state(self) -> int:
        return self.state(*self.goal)

    # ------------------------------------------------------------------ moves
    def actions(self, s: int) -> tuple[str, ...]:
        """The actions offered at state ``s`` (none at the goal; never off the grid)."""
        if s == self.goal_state:
            return ()
        x, y = self.xy(s)
        return tuple(a for a in ACTIONS if 0 <= x + MOVES[a][0] < self.width and 0 <= y + MOVES[a][1] < self.height)

    def step(self, s: int, a: str) -> int:
        """The state action ``a`` leads to from ``s`` (an :class:`InputError` if not offered)."""
        if a not in self.actions(s):
            offered = ", ".join(self.actions(s)) or "none"
            raise InputError("action", a, f"not offered at {self.xy(s)}; offered: {offered}")
        x, y = self.xy(s)
        return self.state(x + MOVES[a][0], y + MOVES[a][1])

    @property
    def next_state(self) -> np.ndarray:
        """(S, A) long: the state each action leads to, -1 where it is not offered."""
        out = np.full((self.n_states, len(ACTIONS)), -1, np.int64)
        for s in range(self.n_states):
            for a in self.actions(s):
                out[s, ACTIONS.index(a)] = self.step(s, a)
        return out

    @property
    def available(self) -> np.ndarray:
        """(S, A) bool: which actions are offered where."""
        return self.next_state >= 0

    # ------------------------------------------------------------------ rewards
    def entry_reward(self, rf: str) -> np.ndarray:
        """(S,) the reward for entering every state under the rf code ``rf``."""
        safe = rf_safe(rf)
        r = self.rewards
        out = np.empty(self.n_states)
        for s, f in enumerate(self.features):
            if f == "y":
                out[s] = r.goal
            elif f == ".":
                out[s] = r.white
            else:
                out[s] = r.safe if safe[COLOUR_CODES.index(f)] else r.dangerous
        return out

    def reward(self, rf: str, s: int, a: str) -> float:
        """The reward of taking ``a`` at ``s`` under ``rf`` (that of the tile entered)."""
        return float(self.entry_reward(rf)[self.step(s, a)])

    @property
    def safe_table(self) -> np.ndarray:
        """(R, 3) bool: whether each colour is safe under each of :attr:`rfs`."""
        return np.array([rf_safe(rf) for rf in self.rfs], bool)
