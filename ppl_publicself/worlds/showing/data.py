"""Ho et al.'s (2016, 2018) demonstrations and learner judgments, read from the user's copy.

The data (converted from the authors' pickles; see the data folder's README) have no licence, so
the package never ships them: :func:`load` reads a folder holding ``teaching_trials.csv``,
``teaching_participants.csv``, ``learning_responses.csv`` and ``grids.json``. Every problem is
an :class:`~ppl_publicself.errors.InputError` naming the file, the field and the value.

* :class:`Demonstration`: one episode of one teacher (``participant`` S0..S57, ``cond`` ``do``
  or ``show``, the ``rf``, the ``phase``, and the state-action sequence: ``states[t]`` the tile
  ``(x, y)`` the teacher was on and ``actions[t]`` the move made there; the last move enters the
  goal, which is not itself recorded);
* :class:`Judgment`: one learner's answer about one colour after one demonstration (the
  teacher, its rf, the learner's and the teacher's instructions, the colour and whether the
  learner said "safe", with the 0-100 confidence rating).

Episodes are checked to be chains of offered moves from consecutive timesteps; the learn and apply
phases hold two known anomalies (S57's interleaved runs, S17's missing timestep 0), which such a
check reports, so only the demonstration phase is read by default.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from ...errors import InputError
from .grid import ACTIONS, MOVES, RF_CODES, Grid

__all__ = ["FILES", "Demonstration", "Judgment", "Participant", "ShowingData", "load"]

#: the files :func:`load` reads
FILES = ("teaching_trials.csv", "teaching_participants.csv", "learning_responses.csv", "grids.json")
_HOW = "point --data at the ho2016 data folder (teaching_trials.csv, learning_responses.csv, ...)"
_TRIAL_COLS = ("participant", "cond", "phase", "episode", "rf", "timestep", "x", "y", "action")
_JUDGE_COLS = ("teacher_inst", "teacher_participant", "learner_inst", "workerid", "rf", "color",
               "safe_dangerous", "confidence")
_PART_COLS = ("participant", "cond", "order")
#: the learner files' colour names, in our names
_COLOUR_NAMES = {"orange": "orange", "purple": "purple", "blue": "cyan"}


@dataclass(frozen=True)
class Demonstration:
    """One episode: who, in which condition and phase, under which rf, and its path."""

    participant: str
    cond: str
    rf: str
    phase: str
    episode: int
    states: tuple[tuple[int, int], ...]
    actions: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.actions)

    def state_indices(self, grid: Grid) -> tuple[int, ...]:
        """The states as indices of ``grid``."""
        return tuple(grid.state(x, y) for x, y in self.states)

    def action_indices(self) -> tuple[int, ...]:
        """The actions as indices into :data:`~ppl_publicself.worlds.showing.grid.ACTIONS`."""
        return tuple(ACTIONS.index(a) for a in self.actions)


@dataclass(frozen=True)
class Judgment:
    """One learner's answer on one colour (``cyan`` where the file says "blue")."""

    teacher: str
    rf: str
    learner_inst: str
    teacher_inst: str
    colour: str
    safe: bool
    confidence: float
    learner: str


@dataclass(frozen=True)
class Participant:
    """A teacher: its id, condition and the undocumented ``order`` (1-4)."""

    participant: str
    cond: str
    order: int


@dataclass(frozen=True)
class ShowingData:
    """Everything :func:`load` read: the grid, the episodes (of the phases asked for), the
    teachers and the learner judgments."""

    grid: Grid
    demonstrations: tuple[Demonstration, ...]
    participants: tuple[Participant, ...]
    judgments: tuple[Judgment, ...]

    def demonstration(self, participant: str, rf: str) -> Demonstration:
        """The demonstration-phase episode of ``participant`` under ``rf``."""
        for d in self.demonstrations:
            if d.participant == participant and d.rf == rf and d.phase == "demonstration":
                return d
        raise InputError("demonstration", (participant, rf), "no such demonstration in the data")


def _file(root: Path, name: str) -> Path:
    p = root / name
    if not p.is_file():
        raise InputError("--data", str(p), f"{name} is missing; {_HOW}")
    return p


def _read(root: Path, name: str, cols):
    import pandas as pd

    p = _file(root, name)
    df = pd.read_csv(p, keep_default_na=False, na_values=[""])
    for c in cols:
        if c not in df.columns:
            raise InputError(f"{name}.columns", c, f"this column is missing; {_HOW}", source=str(p))
    return df, str(p)


def _choice(name: str, src: str, i, col: str, value, allowed) -> str:
    if value not in allowed:
        raise InputError(f"{name}[{i}].{col}", value, f"use one of {', '.join(map(str, allowed))}", source=src)
    return value


def _whole(name: str, src: str, i, col: str, value, lo: int, hi: int) -> int:
    try:
        v = int(value)
        ok = v == value and lo <= v <= hi
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise InputError(f"{name}[{i}].{col}", value, f"use a whole number from {lo} to {hi}", source=src)
    return v


def _episodes(df, src: str, grid: Grid, phases) -> tuple[Demonstration, ...]:
    """The episodes of ``phases``, each checked to be a chain of offered moves from the start."""
    name = "teaching_trials.csv"
    df = df[df["phase"].isin(phases)]
    out = []
    for (part, phase, ep), g in df.groupby(["participant", "phase", "episode"], sort=False):
        g = g.sort_values("timestep")
        i0 = g.index[0]
        cond = _choice(name, src, i0, "cond", g["cond"].iloc[0], ("do", "show"))
        rf = _choice(name, src, i0, "rf", g["rf"].iloc[0], RF_CODES)
        if g["rf"].nunique() != 1 or g["cond"].nunique() != 1:
            raise InputError(f"{name}.rf", (part, phase, ep), "one episode must have one rf and one cond", source=src)
        states, actions = [], []
        for k, (i, row) in enumerate(g.iterrows()):
            _whole(name, src, i, "timestep", row["timestep"], k, k)
            x = _whole(name, src, i, "x", row["x"], 0, grid.width - 1)
            y = _whole(name, src, i, "y", row["y"], 0, grid.height - 1)
            a = _choice(name, src, i, "action", row["action"], ACTIONS)
            if states and (x, y) != _moved(states[-1], actions[-1]):
                raise InputError(f"{name}[{i}].x", (x, y),
                                 f"the previous move leads to {_moved(states[-1], actions[-1])}", source=src)
            if a not in grid.actions(grid.state(x, y)):
                raise InputError(f"{name}[{i}].action", a, f"not offered at {(x, y)}", source=src)
            states.append((x, y))
            actions.append(a)
        out.append(Demonstration(str(part), cond, rf, str(phase), int(ep), tuple(states), tuple(actions)))
    return tuple(out)


def _moved(xy, a):
    return xy[0] + MOVES[a][0], xy[1] + MOVES[a][1]


def _judgments(df, src: str) -> tuple[Judgment, ...]:
    name = "learning_responses.csv"
    out = []
    for i, row in zip(df.index, df.itertuples(index=False)):
        r = row._asdict()
        ti = _choice(name, src, i, "teacher_inst", r["teacher_inst"], ("doing", "showing"))
        li = _choice(name, src, i, "learner_inst", r["learner_inst"], ("doing", "showing"))
        rf = _choice(name, src, i, "rf", r["rf"], RF_CODES)
        colour = _COLOUR_NAMES[_choice(name, src, i, "color", r["color"], tuple(_COLOUR_NAMES))]
        ans = _choice(name, src, i, "safe_dangerous", r["safe_dangerous"], ("safe", "dangerous"))
        conf = _whole(name, src, i, "confidence", r["confidence"], 0, 100)
        out.append(Judgment(str(r["teacher_participant"]), rf, li, ti, colour, ans == "safe", float(conf),
                            str(r["workerid"])))
    return tuple(out)


def load(path, phases=("demonstration",)) -> ShowingData:
    """Read the data folder ``path`` (see the module's docstring): the grid, the episodes of
    ``phases`` (default the demonstration phase, the only one the analyses use), the teachers
    and the learner judgments."""
    if path is None or not str(path):
        raise InputError("--data", path, _HOW)
    root = Path(os.fspath(path)).expanduser()
    if not root.is_dir():
        raise InputError("--data", str(path), f"no such folder; {_HOW}")
    bad = set(phases) - {"learn", "apply", "demonstration"}
    if bad:
        raise InputError("phases", tuple(phases), "use learn, apply and/or demonstration")
    for f in FILES:
        _file(root, f)
    grid = Grid.from_json(root / "grids.json")
    trials, src = _read(root, "teaching_trials.csv", _TRIAL_COLS)
    demos = _episodes(trials, src, grid, tuple(phases))
    parts_df, psrc = _read(root, "teaching_participants.csv", _PART_COLS)
    parts = tuple(Participant(str(r.participant), _choice("teaching_participants.csv", psrc, i, "cond", r.cond,
                                                           ("do", "show")),
                              _whole("teaching_participants.csv", psrc, i, "order", r.order, 1, 4))
                  for i, r in zip(parts_df.index, parts_df[list(_PART_COLS)].itertuples(index=False)))
    judge_df, jsrc = _read(root, "learning_responses.csv", _JUDGE_COLS)
    return ShowingData(grid, demos, parts, _judgments(judge_df[list(_JUDGE_COLS)], jsrc))
