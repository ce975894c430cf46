"""World settings: the field, the actor's body and eyes, the observer's area.

Coordinates
-----------
The field spans ``x in [0, cols]`` and ``y in [0, rows]`` in cell units (one cell is one unit).
Cells are addressed ``(row, col)``: row 0 is the **bottom** row, col 0 the **left** column, and
the centre of cell ``(row, col)`` is ``(col + 0.5, row + 0.5)``. Headings are angles
counterclockwise from east (+x): 0 deg faces right, 90 deg faces up.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ConfigError

__all__ = [
    "ACTIONS",
    "FORWARD",
    "BACKWARD",
    "TURN_CW",
    "TURN_CCW",
    "NOOP",
    "FRUIT_KINDS",
    "ObserverArea",
    "WorldConfig",
]

#: The five actions of the paper, in the order of the action space.
ACTIONS = ("forward", "backward", "turn_cw", "turn_ccw", "noop")
FORWARD, BACKWARD, TURN_CW, TURN_CCW, NOOP = range(5)

# Upper bounds on the world settings, so that a settings file cannot ask for unbounded work or
# memory (a replay runs ``max_steps * substeps`` physics steps and casts ``n_rays`` rays per step).
# They are generous: the paper's world is 7 x 25, 16 substeps, 64 rays, 200 steps.
MAX_SIDE = 200
MAX_FRUITS_PER_KIND = 16
MAX_SUBSTEPS = 256
MAX_RAYS = 1024
MAX_VIEW_RANGE = 1000.0
MAX_STEPS = 100_000
MAX_WALLS = 1000
#: Fruit kinds; index 0 is apple, index 1 is pear everywhere in the package.
FRUIT_KINDS = ("apple", "pear")
#: the intentions a subject attributes: to reach a fruit of one of the kinds
INTENTIONS = FRUIT_KINDS
#: the two sides of the field outside the observer's area
SIDES = ("left", "right")


@dataclass(frozen=True)
class ObserverArea:
    """The observer's observable area: a block of whole cells, bounds inclusive.

    The observer sees a fruit when its centre lies in the area and sees the actor when the actor's
    centre does. Points exactly on the border count as inside.
    """

    cols: tuple[int, int] = (8, 16)
    """First and last column (inclusive) the observer sees; default the middle third of 25."""
    rows: tuple[int, int] | None = None
    """First and last row (inclusive); ``None`` means the full height."""

    def bounds(self, n_rows: int) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` of the area in field units."""
        r0, r1 = self.rows if self.rows is not None else (0, n_rows - 1)
        return float(self.cols[0]), float(self.cols[1] + 1), float(r0), float(r1 + 1)

    def to_dict(self) -> dict[str, Any]:
        return {"cols": list(self.cols), "rows": None if self.rows is None else list(self.rows)}

    @classmethod
    def from_dict(cls, d: Any, *, field_name: str = "observer_area", error=ConfigError) -> "ObserverArea":
        if not isinstance(d, dict):
            raise error(field_name, d, 'expected an object like {"cols": [8, 16], "rows": [0, 6]}')
        unknown = set(d) - {"cols", "rows"}
        if unknown:
            raise error(f"{field_name}.{sorted(unknown)[0]}", d[sorted(unknown)[0]], "allowed keys are 'cols' and 'rows'")

        def pair(key):
            v = d.get(key)
            if v is None and key == "rows":
                return None
            if (
                not isinstance(v, (list, tuple))
                or len(v) != 2
                or not all(isinstance(i, int) and not isinstance(i, bool) for i in v)
            ):
                raise error(f"{field_name}.{key}", v, "expected two integers [first, last] (inclusive)")
            return (int(v[0]), int(v[1]))

        return cls(cols=pair("cols"), rows=pair("rows"))


@dataclass(frozen=True)
class WorldConfig:
    """Every setting of the fruit field. Frozen; make variants with :meth:`replace`.

    The defaults are the paper's world: 7 rows x 25 columns, two apples and two pears, an
    observer who sees the middle third of the columns.
    """

    rows: int = 7
    """Number of cell rows (field height)."""
    cols: int = 25
    """Number of cell columns (field width)."""
    n_apples: int = 2
    """Apples in every layout."""
    n_pears: int = 2
    """Pears in every layout."""
    actor_radius: float = 0.3
    """Radius of the actor's body (cells)."""
    fruit_radius: float = 0.25
    """Radius of a fruit; the actor touches a fruit when centres are closer than the two radii."""
    speed: float = 1.0
    """Top forward speed, cells per step."""
    backward_speed: float = 0.5
    """Top backward speed, cells per step."""
    inertia: float = 0.5
    """Fraction of the velocity kept from one step to the next (0: no inertia)."""
    turn_deg: float = 22.5
    """Heading change of one turn action, degrees."""
    substeps: int = 16
    """Physics substeps per environment step."""
    fov_deg: float = 90.0
    """The actor's angle of view, degrees."""
    view_range: float = 10.0
    """The actor's view distance, cells."""
    n_rays: int = 64
    """Width of the first-person image strip (rays across the angle of view)."""
    observer_area: ObserverArea = field(default_factory=ObserverArea)
    """The block of cells the observer sees."""
    assumed_fov_deg: float | None = None
    """The observer's idea of the actor's angle of view; ``None`` means the true one."""
    assumed_range: float | None = None
    """The observer's idea of the actor's view distance; ``None`` means the true one."""
    walls: tuple[tuple[tuple[float, float], tuple[float, float]], ...] = ()
    """Interior wall segments ``((x0, y0), (x1, y1))`` on grid lines; the border is always walled."""
    max_steps: int = 200
    """Step limit; an episode reaching it is truncated."""
    reward_target: float = 1.5
    """Reward for touching a fruit of the target kind."""
    reward_other: float = -1.5
    """Reward for touching a fruit of the other kind."""
    step_cost: float = -0.002
    """Reward of every other step."""

    def __post_init__(self):
        self._validate()

    # ------------------------------------------------------------------ derived settings
    @property
    def n_fruits(self) -> int:
        return self.n_apples + self.n_pears

    @property
    def fruit_kinds(self) -> tuple[str, ...]:
        """Kinds in canonical slot order: apples first, then pears."""
        return ("apple",) * self.n_apples + ("pear",) * self.n_pears

    @property
    def true_fov(self) -> float:
        """The actor's angle of view in radians."""
        return math.radians(self.fov_deg)

    @property
    def assumed_fov(self) -> float:
        """The observer's assumed angle of view in radians."""
        return math.radians(self.fov_deg if self.assumed_fov_deg is None else self.assumed_fov_deg)

    @property
    def assumed_view_range(self) -> float:
        return self.view_range if self.assumed_range is None else self.assumed_range

    def area_bounds(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` of the observer's area."""
        return self.observer_area.bounds(self.rows)

    def wall_array(self) -> np.ndarray:
        """Interior walls as an ``(S, 2, 2)`` float array (may be empty)."""
        return np.asarray(self.walls, dtype=float).reshape(-1, 2, 2)

    def border_array(self) -> np.ndarray:
        """The four border walls as an ``(4, 2, 2)`` array."""
        w, h = float(self.cols), float(self.rows)
        return np.array(
            [[[0, 0], [w, 0]], [[w, 0], [w, h]], [[w, h], [0, h]], [[0, h], [0, 0]]], dtype=float
        )

    def cell_centers(self) -> np.ndarray:
        """Centres of all cells, shape ``(rows * cols, 2)``, ordered by row then column."""
        r, c = np.meshgrid(np.arange(self.rows), np.arange(self.cols), indexing="ij")
        return np.stack([c.ravel() + 0.5, r.ravel() + 0.5], axis=-1).astype(float)

    def replace(self, **changes) -> "WorldConfig":
        """A copy with some settings changed (validated)."""
        return dataclasses.replace(self, **changes)

    @classmethod
    def small(cls, **changes) -> "WorldConfig":
        """A small world (3 x 9, one apple, one pear) where every latent can be enumerated."""
        base = dict(rows=3, cols=9, n_apples=1, n_pears=1, observer_area=ObserverArea(cols=(3, 5)),
                    view_range=5.0, max_steps=60)
        base.update(changes)
        return cls(**base)

    @classmethod
    def medium(cls, **changes) -> "WorldConfig":
        """A medium world (5 x 13, two apples and two pears, the observer seeing columns 4 to 8)
        where exact probabilistic inference still runs: the anchor for sampling at realistic scale."""
        base = dict(rows=5, cols=13, n_apples=2, n_pears=2, observer_area=ObserverArea(cols=(4, 8)),
                    view_range=6.0, max_steps=80)
        base.update(changes)
        return cls(**base)

    # ------------------------------------------------------------------ (de)serialisation
    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["observer_area"] = self.observer_area.to_dict()
        d["walls"] = [[list(p0), list(p1)] for p0, p1 in self.walls]
        return d

    @classmethod
    def from_dict(cls, d: Any, *, field_prefix: str = "world") -> "WorldConfig":
        if not isinstance(d, dict):
            raise ConfigError(field_prefix, d, "expected an object of world settings")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ConfigError(f"{field_prefix}.{unknown[0]}", d[unknown[0]], f"not a world setting; known settings: {', '.join(sorted(names))}")
        kw = dict(d)
        if "observer_area" in kw:
            kw["observer_area"] = ObserverArea.from_dict(kw["observer_area"], field_name=f"{field_prefix}.observer_area")
        if "walls" in kw:
            walls = kw["walls"]
            try:
                kw["walls"] = tuple((tuple(map(float, p0)), tuple(map(float, p1))) for p0, p1 in walls)
            except (TypeError, ValueError):
                raise ConfigError(f"{field_prefix}.walls", walls, "expected a list of [[x0, y0], [x1, y1]] segments") from None
        return cls(**kw)

    # ------------------------------------------------------------------ validation
    def _validate(self) -> None:
        def need(name, ok, hint):
            if not ok:
                raise ConfigError(name, getattr(self, name), hint)

        def is_int(v):
            return isinstance(v, (int, np.integer)) and not isinstance(v, bool)

        def is_num(v):
            return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) and math.isfinite(v)

        need("rows", is_int(self.rows) and 1 <= self.rows <= MAX_SIDE, f"use a whole number of rows from 1 to {MAX_SIDE}")
        need("cols", is_int(self.cols) and 1 <= self.cols <= MAX_SIDE, f"use a whole number of columns from 1 to {MAX_SIDE}")
        need("n_apples", is_int(self.n_apples) and 0 <= self.n_apples <= MAX_FRUITS_PER_KIND,
             f"use a whole number of apples from 0 to {MAX_FRUITS_PER_KIND}")
        need("n_pears", is_int(self.n_pears) and 0 <= self.n_pears <= MAX_FRUITS_PER_KIND,
             f"use a whole number of pears from 0 to {MAX_FRUITS_PER_KIND}")
        need("n_apples", self.n_apples + self.n_pears + 1 <= self.rows * self.cols, "too many objects for the grid")
        for name in ("actor_radius", "fruit_radius"):
            need(name, is_num(getattr(self, name)) and 0 < getattr(self, name) < 0.5, "use a number in (0, 0.5) cells")
        for name in ("speed", "backward_speed", "view_range"):
            need(name, is_num(getattr(self, name)) and getattr(self, name) > 0, "use a positive number")
        need("speed", self.speed <= 2.0, "at most 2 cells per step, or the actor skips past fruits")
        need("inertia", is_num(self.inertia) and 0 <= self.inertia < 1, "use a number in [0, 1)")
        need("turn_deg", is_num(self.turn_deg) and 0 < self.turn_deg <= 180, "use degrees in (0, 180]")
        need("substeps", is_int(self.substeps) and 1 <= self.substeps <= MAX_SUBSTEPS,
             f"use a whole number of physics substeps from 1 to {MAX_SUBSTEPS}")
        need("fov_deg", is_num(self.fov_deg) and 0 < self.fov_deg < 360, "use degrees in (0, 360)")
        need("view_range", self.view_range <= MAX_VIEW_RANGE, f"at most {MAX_VIEW_RANGE:g} cells")
        need("n_rays", is_int(self.n_rays) and 2 <= self.n_rays <= MAX_RAYS, f"use a whole number of rays from 2 to {MAX_RAYS}")
        need("max_steps", is_int(self.max_steps) and 1 <= self.max_steps <= MAX_STEPS,
             f"use a whole number of steps from 1 to {MAX_STEPS:,}")
        if self.assumed_fov_deg is not None:
            need("assumed_fov_deg", is_num(self.assumed_fov_deg) and 0 < self.assumed_fov_deg < 360, "use degrees in (0, 360) or null")
        if self.assumed_range is not None:
            need("assumed_range", is_num(self.assumed_range) and self.assumed_range > 0, "use a positive number or null")
        for name in ("reward_target", "reward_other", "step_cost"):
            need(name, is_num(getattr(self, name)), "use a finite number")
        need("observer_area", isinstance(self.observer_area, ObserverArea), "use an ObserverArea")
        c0, c1 = self.observer_area.cols
        if not (0 <= c0 <= c1 < self.cols):
            raise ConfigError("observer_area.cols", [c0, c1], f"need 0 <= first <= last <= {self.cols - 1}")
        if self.observer_area.rows is not None:
            r0, r1 = self.observer_area.rows
            if not (0 <= r0 <= r1 < self.rows):
                raise ConfigError("observer_area.rows", [r0, r1], f"need 0 <= first <= last <= {self.rows - 1}")
        if len(self.walls) > MAX_WALLS:
            raise ConfigError("walls", f"{len(self.walls)} segments", f"at most {MAX_WALLS}; merge collinear segments")
        for i, seg in enumerate(self.walls):
            arr = np.asarray(seg, dtype=float)
            ok = arr.shape == (2, 2) and np.all(arr == np.round(arr))
            ok = ok and (arr[0, 0] == arr[1, 0] or arr[0, 1] == arr[1, 1]) and not np.all(arr[0] == arr[1])
            ok = ok and np.all((arr[:, 0] >= 0) & (arr[:, 0] <= self.cols) & (arr[:, 1] >= 0) & (arr[:, 1] <= self.rows))
            if not ok:
                raise ConfigError(f"walls[{i}]", seg, "a wall is an axis-aligned segment [[x0, y0], [x1, y1]] on integer grid lines inside the field")
