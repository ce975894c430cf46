"""The food-truck campus of Baker, Jara-Ettinger, Saxe and Tenenbaum (2017), experiment 1.

A student walks a grid of ``cols x rows`` cells (15 x 5 in every stimulus) around a wall. Trucks
stand in parking spots: Korean (K) in the near spot, and in the far spot Lebanese (L), Mexican
(M) or nothing. The student knows the layout and the near truck but not what stands in the far
spot; the possible worlds of a map (:class:`Campus`) differ only in that. The observer, like the
people in the experiment, sees the whole campus and knows the true world.

Cells are ``(x, y)`` with ``x`` in ``1..cols`` and ``y`` in ``1..rows``, as in the original
stimuli; cell ``(x, y)`` is the unit square ``[x, x+1] x [y, y+1]``. A cell's *index* counts
column-major from 0 (``(x - 1) + (y - 1) * cols``, the original's 1-based linear index minus
one), and one more index, ``campus.finished``, is the absorbing state after eating.

Actions, in the original's order: stay, west, east, south, north, eat. Moves into a wall or off
the grid leave the student where it is; *eat* at a cell with a truck ends the walk (the student
enters ``finished``), elsewhere it does nothing.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...errors import InputError

__all__ = ["ACTIONS", "TRUCKS", "FAR_OPTIONS", "World", "Campus"]

#: the student's actions (original order); moves are (dx, dy)
ACTIONS = ("stay", "west", "east", "south", "north", "eat")
_MOVES = ((0, 0), (-1, 0), (1, 0), (0, -1), (0, 1), (0, 0))
EAT = 5
#: the trucks, in the order of every desire vector
TRUCKS = ("K", "L", "M")
#: what the far spot may hold, in the order of every belief vector (the original's worlds 1, 2, 3)
FAR_OPTIONS = ("L", "M", "nothing")


@dataclass(frozen=True)
class World:
    """One possible world: the grid, its walls (``(x, y, width, height)`` in cells) and where each
    truck stands (``None`` where it is absent)."""

    cols: int
    rows: int
    walls: tuple[tuple[int, int, int, int], ...]
    trucks: tuple[tuple[int, int] | None, ...]  # one per TRUCKS

    def __post_init__(self):
        for name, v, hi in (("cols", self.cols, 200), ("rows", self.rows, 200)):
            if not isinstance(v, (int, np.integer)) or not 1 <= v <= hi:
                raise InputError(f"world.{name}", v, f"use a whole number of cells from 1 to {hi}")
        if len(self.trucks) != len(TRUCKS):
            raise InputError("world.trucks", self.trucks, f"give one position (or None) for each of {TRUCKS}")
        for i, p in enumerate(self.trucks):
            if p is not None and not (1 <= p[0] <= self.cols and 1 <= p[1] <= self.rows):
                raise InputError(f"world.trucks[{TRUCKS[i]}]", p, f"use a cell inside 1..{self.cols} x 1..{self.rows}")

    @property
    def n_cells(self) -> int:
        return self.cols * self.rows

    def wall_mask(self) -> np.ndarray:
        """``(n_cells,)`` bool: cells covered by a wall."""
        m = np.zeros(self.n_cells, bool)
        for x, y, w, h in self.walls:
            for xi in range(x, x + w):
                for yi in range(y, y + h):
                    if 1 <= xi <= self.cols and 1 <= yi <= self.rows:
                        m[self.index(xi, yi)] = True
        return m

    def index(self, x: int, y: int) -> int:
        return (x - 1) + (y - 1) * self.cols

    def cell(self, index: int) -> tuple[int, int]:
        return index % self.cols + 1, index // self.cols + 1


@dataclass(frozen=True)
class Campus:
    """A map as the student knows it: its possible worlds, in :data:`FAR_OPTIONS` order (they
    share the grid and the walls and differ in what stands in the far spot)."""

    worlds: tuple[World, ...]
    _cache: dict = field(default_factory=dict, compare=False, hash=False, repr=False)

    def __post_init__(self):
        if not self.worlds:
            raise InputError("campus.worlds", self.worlds, "give at least one possible world")
        w0 = self.worlds[0]
        for i, w in enumerate(self.worlds):
            if (w.cols, w.rows, w.walls) != (w0.cols, w0.rows, w0.walls):
                raise InputError(f"campus.worlds[{i}]", (w.cols, w.rows, w.walls),
                                 "every possible world of a map must share its grid and walls")

    def __hash__(self):
        return hash(self.worlds)

    @property
    def n_worlds(self) -> int:
        return len(self.worlds)

    @property
    def cols(self) -> int:
        return self.worlds[0].cols

    @property
    def rows(self) -> int:
        return self.worlds[0].rows

    @property
    def walls(self):
        return self.worlds[0].walls

    @property
    def n_states(self) -> int:
        """Cells plus the absorbing ``finished`` state."""
        return self.worlds[0].n_cells + 1

    @property
    def finished(self) -> int:
        return self.worlds[0].n_cells

    def open_cells(self) -> np.ndarray:
        """``(n_states,)`` bool: cells the student can stand in (and ``finished``)."""
        return np.append(~self.worlds[0].wall_mask(), True)

    def transitions(self) -> np.ndarray:
        """``T[w, a, c, c2] = P(c2 | c, a, w)`` (deterministic moves; wall cells stay put)."""
        if "T" in self._cache:
            return self._cache["T"]
        n, W = self.n_states, self.n_worlds
        w0 = self.worlds[0]
        ok = self.open_cells()
        T = np.zeros((W, len(ACTIONS), n, n))
        for w, world in enumerate(self.worlds):
            goals = {world.index(*p) for p in world.trucks if p is not None}
            for c in range(n - 1):
                x, y = w0.cell(c)
                for a, (dx, dy) in enumerate(_MOVES):
                    if a == EAT:
                        T[w, a, c, self.finished if c in goals else c] = 1.0
                        continue
                    nx, ny = x + dx, y + dy
                    inside = 1 <= nx <= w0.cols and 1 <= ny <= w0.rows
                    c2 = w0.index(nx, ny) if inside else c
                    T[w, a, c, c2 if ok[c2] else c] = 1.0
            T[w, :, self.finished, self.finished] = 1.0
        self._cache["T"] = T
        return T

    def goal_rewards(self, utilities: np.ndarray) -> np.ndarray:
        """``R[g, w, c]``: what eating at ``c`` in world ``w`` is worth under utility vector
        ``utilities[g]`` (one utility per :data:`TRUCKS`), 0 where no truck stands."""
        utilities = np.atleast_2d(np.asarray(utilities, float))
        R = np.zeros((len(utilities), self.n_worlds, self.n_states))
        for w, world in enumerate(self.worlds):
            for k, p in enumerate(world.trucks):
                if p is not None:
                    R[:, w, world.index(*p)] += utilities[:, k]
        return R

    def far_spot(self) -> int | None:
        """Index of the cell whose content differs between the possible worlds (the far spot)."""
        sets = [{(k, p) for k, p in enumerate(w.trucks) if p is not None} for w in self.worlds]
        cells = {p for s in sets for _, p in s} - {p for _, p in set.intersection(*sets)}
        if not cells:
            return None
        if len(cells) > 1:
            raise InputError("campus.worlds", sorted(cells), "the possible worlds may differ in one spot only")
        return self.worlds[0].index(*cells.pop())
