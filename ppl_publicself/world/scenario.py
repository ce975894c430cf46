"""Scenarios: where the fruits lie and how the actor starts.

A scenario is JSON. The minimal form is::

    {"fruits": [{"kind": "apple", "cell": [row, col]}, ...],
     "actor": {"cell": [row, col], "heading_deg": 90}}

with ``row`` in ``0..rows-1`` (0 is the bottom row) and ``col`` in ``0..cols-1``. Optional fields:
``"observer_area": {"cols": [first, last], "rows": [first, last]}`` overrides the world's
observer area, ``"name"`` labels the scenario, and any other field is kept as metadata.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from ..errors import ScenarioError
from .config import FRUIT_KINDS, ObserverArea, WorldConfig

__all__ = ["Fruit", "Scenario", "random_scenario", "read_json_file"]


@dataclass(frozen=True)
class Fruit:
    """One fruit: its kind (``"apple"`` or ``"pear"``) and its cell ``(row, col)``."""

    kind: str
    cell: tuple[int, int]

    @property
    def xy(self) -> tuple[float, float]:
        """Centre of the fruit's cell in field units."""
        return (self.cell[1] + 0.5, self.cell[0] + 0.5)

    @property
    def kind_index(self) -> int:
        return FRUIT_KINDS.index(self.kind)


def _is_int(v) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, bool)


def _is_number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)


@dataclass(frozen=True)
class Scenario:
    """A fruit layout and the actor's start. Build one with :meth:`from_dict`, :meth:`load` or
    :func:`random_scenario`; validation happens against a :class:`WorldConfig`."""

    fruits: tuple[Fruit, ...]
    actor_cell: tuple[int, int]
    heading_deg: float
    observer_area: ObserverArea | None = None
    name: str | None = None
    extra: dict[str, Any] = field(default_factory=dict, compare=False)

    # ------------------------------------------------------------------ views of the data
    @property
    def actor_xy(self) -> tuple[float, float]:
        return (self.actor_cell[1] + 0.5, self.actor_cell[0] + 0.5)

    @property
    def heading(self) -> float:
        """Initial heading in radians."""
        return math.radians(self.heading_deg)

    def fruit_xy(self) -> np.ndarray:
        """Fruit centres, ``(F, 2)``, in scenario order."""
        return np.array([f.xy for f in self.fruits], dtype=float).reshape(-1, 2)

    def fruit_kinds(self) -> np.ndarray:
        """Fruit kinds as indices (0 apple, 1 pear), ``(F,)``."""
        return np.array([f.kind_index for f in self.fruits], dtype=np.int64)

    def world_config(self, config: WorldConfig | None = None) -> WorldConfig:
        """``config`` with this scenario's observer area, if it sets one."""
        config = config or WorldConfig()
        if self.observer_area is None:
            return config
        return config.replace(observer_area=self.observer_area)

    # ------------------------------------------------------------------ edits (counterfactuals)
    def swapped(self) -> "Scenario":
        """The same scenario with every apple turned into a pear and vice versa."""
        other = {"apple": "pear", "pear": "apple"}
        return replace(self, fruits=tuple(Fruit(other[f.kind], f.cell) for f in self.fruits))

    def with_fruit(self, index: int, *, cell: Iterable[int] | None = None, kind: str | None = None,
                   config: WorldConfig | None = None) -> "Scenario":
        """A copy with fruit ``index`` moved to ``cell`` and/or changed to ``kind`` (validated)."""
        d = self.to_dict()
        if cell is not None:
            d["fruits"][index]["cell"] = list(cell)
        if kind is not None:
            d["fruits"][index]["kind"] = kind
        return Scenario.from_dict(d, config)

    # ------------------------------------------------------------------ (de)serialisation
    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = dict(self.extra)
        if self.name is not None:
            d["name"] = self.name
        d["fruits"] = [{"kind": f.kind, "cell": list(f.cell)} for f in self.fruits]
        d["actor"] = {"cell": list(self.actor_cell), "heading_deg": self.heading_deg}
        if self.observer_area is not None:
            d["observer_area"] = self.observer_area.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: Any, config: WorldConfig | None = None, *, source: str | None = None) -> "Scenario":
        """Validate and build a scenario; errors name the field, the value and what is allowed."""
        config = config or WorldConfig()

        def err(fieldname, value, hint):
            return ScenarioError(fieldname, value, hint, source=source)

        if not isinstance(d, dict):
            raise err("scenario", d, 'expected a JSON object with "fruits" and "actor"')
        for key in ("fruits", "actor"):
            if key not in d:
                raise err(key, None, f'missing; a scenario needs "fruits" (a list of {config.n_fruits}) and "actor"')

        def cell(value, fieldname):
            if not isinstance(value, (list, tuple)) or len(value) != 2 or not all(_is_int(v) for v in value):
                raise err(fieldname, value, "expected [row, col], two integers")
            r, c = int(value[0]), int(value[1])
            if not (0 <= r < config.rows and 0 <= c < config.cols):
                raise err(fieldname, list(value), f"off the grid; row must be 0..{config.rows - 1} and col 0..{config.cols - 1}")
            return (r, c)

        raw = d["fruits"]
        if not isinstance(raw, list):
            raise err("fruits", raw, "expected a list of fruits")
        if len(raw) != config.n_fruits:
            raise err("fruits", f"{len(raw)} entries", f"the world has {config.n_apples} apple(s) and {config.n_pears} pear(s): give exactly {config.n_fruits} fruits")
        fruits = []
        for i, f in enumerate(raw):
            if not isinstance(f, dict):
                raise err(f"fruits[{i}]", f, 'expected {"kind": "apple" or "pear", "cell": [row, col]}')
            kind = f.get("kind")
            if kind not in FRUIT_KINDS:
                raise err(f"fruits[{i}].kind", kind, "unknown fruit kind; use 'apple' or 'pear'")
            fruits.append(Fruit(kind, cell(f.get("cell"), f"fruits[{i}].cell")))
            unknown = set(f) - {"kind", "cell"}
            if unknown:
                k = sorted(unknown, key=str)[0]
                raise err(f"fruits[{i}].{k}", f[k], "allowed keys are 'kind' and 'cell'")
        for kind, want in (("apple", config.n_apples), ("pear", config.n_pears)):
            have = sum(f.kind == kind for f in fruits)
            if have != want:
                raise err("fruits", f"{have} {kind}(s)", f"the world has exactly {config.n_apples} apple(s) and {config.n_pears} pear(s)")

        actor = d["actor"]
        if not isinstance(actor, dict):
            raise err("actor", actor, 'expected {"cell": [row, col], "heading_deg": number}')
        acell = cell(actor.get("cell"), "actor.cell")
        heading = actor.get("heading_deg")
        if not _is_number(heading) or not math.isfinite(float(heading)):
            raise err("actor.heading_deg", heading, "expected a finite number of degrees (0 faces right, 90 faces up)")
        unknown = set(actor) - {"cell", "heading_deg"}
        if unknown:
            k = sorted(unknown)[0]
            raise err(f"actor.{k}", actor[k], "allowed keys are 'cell' and 'heading_deg'")

        occupied: dict[tuple[int, int], str] = {}
        for i, f in enumerate(fruits):
            if f.cell in occupied:
                raise err(f"fruits[{i}].cell", list(f.cell), f"two objects in one cell (also {occupied[f.cell]}); every object needs its own cell")
            occupied[f.cell] = f"fruits[{i}]"
        if acell in occupied:
            raise err("actor.cell", list(acell), f"two objects in one cell (also {occupied[acell]}); every object needs its own cell")

        area = None
        if d.get("observer_area") is not None:
            area = ObserverArea.from_dict(d["observer_area"], field_name="observer_area",
                                          error=lambda f_, v, h: err(f_, v, h))
            c0, c1 = area.cols
            if not (0 <= c0 <= c1 < config.cols):
                raise err("observer_area.cols", [c0, c1], f"need 0 <= first <= last <= {config.cols - 1}")
            if area.rows is not None and not (0 <= area.rows[0] <= area.rows[1] < config.rows):
                raise err("observer_area.rows", list(area.rows), f"need 0 <= first <= last <= {config.rows - 1}")
        name = d.get("name")
        if name is not None and not isinstance(name, str):
            raise err("name", name, "expected a string")
        extra = {k: v for k, v in d.items() if k not in {"fruits", "actor", "observer_area", "name"}}
        return cls(tuple(fruits), acell, float(heading), area, name, extra)

    @classmethod
    def load(cls, path: str | os.PathLike, config: WorldConfig | None = None) -> "Scenario":
        """Read and validate a scenario file."""
        d = read_json_file(path, ScenarioError, "scenario")
        return cls.from_dict(d, config, source=str(path))

    def save(self, path: str | os.PathLike) -> None:
        from ..output import write_json

        write_json(path, self.to_dict())


def random_scenario(seed: int | np.random.Generator | None, config: WorldConfig | None = None) -> Scenario:
    """A random scenario: fruits at distinct random cells, the actor at a free cell with a random
    whole-degree heading. The same seed gives the same scenario."""
    config = config or WorldConfig()
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    n_cells = config.rows * config.cols
    picks = rng.choice(n_cells, size=config.n_fruits + 1, replace=False)
    cells = [(int(p // config.cols), int(p % config.cols)) for p in picks]
    kinds = config.fruit_kinds
    fruits = tuple(Fruit(k, c) for k, c in zip(kinds, cells[:-1]))
    heading = float(rng.integers(0, 360))
    return Scenario(fruits, cells[-1], heading)


MAX_JSON_DEPTH = 32  # scenario and episode files nest 4 levels deep; anything far deeper is not one
MAX_JSON_DIGITS = 20  # digits of the largest integer accepted (2**64 has 20); longer ones are not world data


class _JSONRefusal(Exception):
    """A value the JSON reader refuses while parsing (carries the value and the fix)."""

    def __init__(self, value, hint):
        super().__init__(hint)
        self.value, self.hint = value, hint


def _parse_int(text: str) -> int:
    """JSON integers, refusing ones longer than :data:`MAX_JSON_DIGITS` digits."""
    if len(text.lstrip("-")) > MAX_JSON_DIGITS:
        raise _JSONRefusal(f"{text[:12]}... ({len(text)} characters)",
                           f"an integer of more than {MAX_JSON_DIGITS} digits; no world value is that large")
    return int(text)


def _parse_float(text: str) -> float:
    """JSON numbers with a fraction or exponent, refusing ones that overflow to infinity."""
    v = float(text)
    if not math.isfinite(v):
        raise _JSONRefusal(text[:40], "a number too large for a float; use a finite number")
    return v


def _parse_constant(text: str):
    """``NaN``, ``Infinity`` and ``-Infinity``: not JSON, refused."""
    raise _JSONRefusal(text, "not standard JSON (NaN and Infinity are not numbers here); use a finite number")


def _depth(obj: Any) -> int:
    """How deeply lists and objects nest in ``obj`` (0 for a scalar), without recursion."""
    deepest, todo = 0, [(obj, 1)]
    while todo:
        o, d = todo.pop()
        if isinstance(o, (list, dict)):
            deepest = max(deepest, d)
            todo += [(v, d + 1) for v in (o.values() if isinstance(o, dict) else o)]
    return deepest


def read_json_file(path: str | os.PathLike, error: type = ScenarioError, what: str = "scenario") -> Any:
    """Read a JSON file of the package (a scenario or an episode), refusing with ``error``:
    an unreadable or non-regular file (a FIFO would block), bytes that are not UTF-8, invalid JSON,
    NaN/Infinity, numbers beyond a float, integers of more than :data:`MAX_JSON_DIGITS` digits,
    and nesting deeper than :data:`MAX_JSON_DEPTH`."""
    path = Path(path)
    src = str(path)
    a_what = f"{'an' if what[0] in 'aeiou' else 'a'} {what}"
    try:
        if path.exists() and not path.is_file():
            raise error("path", src, f"is not a regular file; give the path of {a_what} JSON file")
        data = path.read_bytes()
    except OSError as e:
        raise error("path", src, f"cannot read the {what} file ({e.strerror})") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise error(what, f"byte {e.start}", f"not UTF-8 text; {a_what} file is JSON in UTF-8", source=src) from None
    try:
        d = json.loads(text, parse_int=_parse_int, parse_float=_parse_float, parse_constant=_parse_constant)
    except json.JSONDecodeError as e:
        raise error(what, f"line {e.lineno} column {e.colno}", f"not valid JSON ({e.msg})", source=src) from None
    except _JSONRefusal as e:
        raise error(what, e.value, e.hint, source=src) from None
    except RecursionError:
        raise error(what, "(nesting)", f"nested too deeply to be {a_what} file (at most {MAX_JSON_DEPTH} levels)",
                    source=src) from None
    if _depth(d) > MAX_JSON_DEPTH:
        raise error(what, "(nesting)", f"nested {_depth(d)} levels deep; {a_what} file has at most {MAX_JSON_DEPTH}",
                    source=src)
    return d
