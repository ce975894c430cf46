"""Baker et al.'s (2017) stimuli, human judgments and model predictions, read from the user's copy.

The files come from the public repository ``clbaker/BToM`` (folder ``BeliefDesireInference``),
which has no licence: the package never ships them. Point :func:`load` at a clone of that
repository, at its ``BeliefDesireInference`` folder, or at any folder holding the ``.mat`` files
(``stimuli.mat``, ``human_data.mat``, ``btom_results_complete.mat``, ...).

A scenario is numbered from 1 as in the original. Its path is a list of state indices (cells
counted column-major from 0, then ``finished``; see :mod:`.campus`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ...errors import InputError
from .campus import TRUCKS, Campus, World

__all__ = ["TruckScenario", "BakerData", "load", "find_file", "EXCLUDED", "BETAS", "MODEL_FILES"]

#: scenarios the original analysis leaves out (1-based)
EXCLUDED = (11, 12, 22, 71, 72)
#: the original's grid of Boltzmann rationalities, 0.5:0.5:10
BETAS = tuple(0.5 * k for k in range(1, 21))
#: Baker's shipped predictions, by model name
MODEL_FILES = {"btom": "btom_results_complete.mat", "truebelief": "truebelief_results_complete.mat",
               "nocost": "nocost_results_complete.mat", "motionheuristic": "motionheuristic_results_complete.mat"}
_HOW = ("give --data a clone of the public repository clbaker/BToM (git clone it), its BeliefDesireInference "
        "folder, or a folder holding its .mat files")
#: where each file lies inside a clone, besides the folder itself
_SUBDIRS = ("", "data", "BeliefDesireInference/data", "code/visilibity", "BeliefDesireInference/code/visilibity")


@dataclass(frozen=True)
class TruckScenario:
    """One stimulus: its number (from 1), the map as the student knows it, the true world (index
    into ``campus.worlds``), the path, and the original's labels."""

    number: int
    campus: Campus
    world: int
    path: tuple[int, ...]
    finished: bool
    irrational: bool
    condition: tuple[int, ...]


def find_file(data, name: str) -> Path:
    """The file ``name`` under the data path ``data`` (see the module docstring)."""
    root = Path(os.fspath(data)).expanduser()
    if not root.exists():
        raise InputError("--data", str(data), f"no such folder; {_HOW}")
    if root.is_file():
        root = root.parent
    for sub in _SUBDIRS:
        p = root / sub / name
        if p.is_file():
            return p
    raise InputError("--data", str(data), f"holds no {name}; {_HOW}")


def _loadmat(path: Path) -> dict:
    import scipy.io as sio

    try:
        return sio.loadmat(path, squeeze_me=True, struct_as_record=False)
    except Exception as e:  # scipy raises several kinds for a damaged file
        raise InputError("--data", str(path), f"is not a readable MATLAB file ({type(e).__name__}: {e}); "
                         f"replace it with the original from clbaker/BToM") from e


def _need(obj, name: str, path: Path):
    if isinstance(obj, dict):
        if name not in obj:
            raise InputError("--data", str(path), f"has no variable {name!r}; is it the original file?")
        return obj[name]
    if not hasattr(obj, name):
        raise InputError("--data", str(path), f"has no field {name!r}; is it the original file?")
    return getattr(obj, name)


def _numbers(obj, name: str, path: Path, *, ndim: int | None = None) -> np.ndarray:
    """``obj`` (a variable or field of a file) as finite floats, else an :class:`InputError`
    naming the file, the variable and what it holds."""
    try:
        a = np.asarray(obj, dtype=float)
    except (TypeError, ValueError):
        kind = type(np.asarray(obj).flat[0]).__name__ if np.asarray(obj).size else "nothing"
        raise InputError("--data", str(path), f"{name} holds {kind} values, not numbers; replace the file with the "
                         "original from clbaker/BToM") from None
    if ndim is not None and a.ndim != ndim:
        raise InputError("--data", str(path), f"{name} has shape {a.shape}, not {ndim} dimensions; replace the file "
                         "with the original from clbaker/BToM")
    if not np.all(np.isfinite(a)):
        raise InputError("--data", str(path), f"{name} holds NaN or infinite values; replace the file with the "
                         "original from clbaker/BToM")
    return a


def _ints(obj, name: str, path: Path) -> np.ndarray:
    """``obj`` as whole numbers (1-D), else an :class:`InputError`."""
    a = np.atleast_1d(_numbers(obj, name, path)).ravel()
    if not np.all(a == np.round(a)):
        raise InputError("--data", str(path), f"{name} = {a.tolist()} holds numbers that are not whole; replace the "
                         "file with the original from clbaker/BToM")
    return a.astype(int)


def _flag(obj, name: str, path: Path) -> bool:
    """A 0/1 flag of the original (``finished``, ``irrational``)."""
    if isinstance(obj, (str, np.str_)) or np.asarray(obj).dtype.kind in "USO":
        raise InputError("--data", str(path), f"{name} = {obj!r}: a flag of the original is 0 or 1; replace the "
                         "file with the original from clbaker/BToM")
    a = _ints(obj, name, path)
    if a.size != 1 or a[0] not in (0, 1):
        raise InputError("--data", str(path), f"{name} = {a.tolist()}: a flag of the original is 0 or 1; replace "
                         "the file with the original from clbaker/BToM")
    return bool(a[0])


def _world(s, path: Path) -> World:
    size = _ints(_need(s, "graph_sz", path), "graph_sz", path)
    pose_raw = _ints(_need(s, "obst_pose", path), "obst_pose", path)
    sz_raw = _ints(_need(s, "obst_sz", path), "obst_sz", path)
    if pose_raw.size % 2 or pose_raw.size != sz_raw.size:
        raise InputError("--data", str(path), f"obst_pose ({pose_raw.size} numbers) and obst_sz ({sz_raw.size}) "
                         "should hold two numbers per obstacle each; replace the file with the original")
    pose = np.atleast_2d(pose_raw.reshape(2, -1).T)
    sz = np.atleast_2d(sz_raw.reshape(2, -1).T)
    goals = _need(s, "goal_pose", path)
    trucks = []
    for g in np.atleast_1d(goals):
        g = _ints(g, "goal_pose", path) if np.asarray(g).size else np.zeros(0, int)
        trucks.append(None if g.size == 0 else (int(g[0]), int(g[1])))
    if size.shape != (2,) or len(trucks) != len(TRUCKS):
        raise InputError("--data", str(path), "a world needs graph_sz [cols rows] and one goal_pose per truck K, L, M")
    return World(int(size[0]), int(size[1]), tuple((int(p[0]), int(p[1]), int(z[0]), int(z[1])) for p, z in zip(pose, sz)),
                 tuple(trucks))


class BakerData:
    """The data set at ``path``: scenarios, human judgments and Baker's predictions (read lazily)."""

    def __init__(self, path):
        self.path = Path(os.fspath(path)).expanduser()
        self._stimuli = find_file(path, "stimuli.mat")

    # ---------------------------------------------------------------- stimuli
    @property
    def campuses(self) -> tuple[Campus, ...]:
        return _campuses(self._stimuli)

    @property
    def scenarios(self) -> tuple[TruckScenario, ...]:
        return _scenarios(self._stimuli)

    def scenario(self, number: int) -> TruckScenario:
        sc = self.scenarios
        if not isinstance(number, (int, np.integer)) or not 1 <= number <= len(sc):
            raise InputError("scenario", number, f"use a scenario number from 1 to {len(sc)}")
        return sc[number - 1]

    # ---------------------------------------------------------------- judgments
    def human(self) -> dict[str, np.ndarray]:
        """Mean judgments, ``(78, 3)`` each: ``desire`` (ratings 1 to 7, K L M) and ``belief``
        (normalised, L M nothing); ``desire_all``/``belief_all`` ``(16, 78, 3)`` per participant."""
        path = find_file(self.path, "human_data.mat")
        d = _loadmat(path)
        out = {"desire": _numbers(_need(d, "des_inf_mean", path), "des_inf_mean", path, ndim=2).T,
               "belief": _numbers(_need(d, "bel_inf_mean_norm", path), "bel_inf_mean_norm", path, ndim=2).T,
               "desire_all": np.transpose(_numbers(_need(d, "des_inf", path), "des_inf", path, ndim=3), (2, 1, 0)),
               "belief_all": np.transpose(_numbers(_need(d, "bel_inf", path), "bel_inf", path, ndim=3), (2, 1, 0))}
        n = len(self.scenarios)
        for k in ("desire", "belief"):
            if out[k].shape != (n, 3) or not np.all(np.isfinite(out[k])):
                raise InputError("--data", str(path), f"{k} judgments should be 3 x {n} finite numbers")
        return out

    def baker_predictions(self, model: str = "btom") -> dict[str, np.ndarray]:
        """Baker's shipped predictions: ``desire``, ``belief`` ``(n_beta, 78, 3)`` and ``betas``."""
        if model not in MODEL_FILES:
            raise InputError("model", model, f"use one of {sorted(MODEL_FILES)}")
        path = find_file(self.path, MODEL_FILES[model])
        d = _loadmat(path)
        des = _numbers(_need(d, "desire_model", path), "desire_model", path)
        bel = _numbers(_need(d, "belief_model", path), "belief_model", path)
        if des.ndim == 2:
            des, bel = des[..., None], bel[..., None]
        raw_betas = d.get("beta_score_values")
        betas = (np.array([np.nan]) if raw_betas is None  # the motion heuristic has no beta
                 else np.atleast_1d(_numbers(raw_betas, "beta_score_values", path)).ravel())
        n = len(self.scenarios)
        for name, a in (("desire_model", des), ("belief_model", bel)):
            if a.ndim != 3 or a.shape[:2] != (3, n) or a.shape[2] != len(betas):
                raise InputError("--data", str(path), f"{name} has shape {a.shape}; Baker's predictions are 3 x {n} "
                                 f"x {len(betas)} (options x scenarios x betas); replace the file with the original")
        return {"desire": np.transpose(des, (2, 1, 0)), "belief": np.transpose(bel, (2, 1, 0)), "betas": betas}

    def observation_distribution(self) -> list[np.ndarray]:
        """The original's precomputed ``obs_dist`` per map, as ``O[w, c, o]`` (see
        :func:`~.isovist.observation_table`; the original's symbols: nothing, L, M, unseen)."""
        path = find_file(self.path, "observation_distribution.mat")
        od = _need(_loadmat(path), "obs_dist", path)
        out = []
        for o in np.atleast_1d(od):
            o = np.asarray(o, float)  # (obs, states, worlds); symbols 0 nothing, 2 L, 3 M, 4 unseen
            out.append(np.transpose(o, (2, 1, 0))[:, :, [1, 2, 0, 3]])
        return out


@lru_cache(maxsize=8)
def _campuses(path: Path) -> tuple[Campus, ...]:
    d = _loadmat(path)
    worlds = _need(d, "worlds", path)
    return tuple(Campus(tuple(_world(w, path) for w in np.atleast_1d(ws))) for ws in np.atleast_1d(worlds))


@lru_cache(maxsize=8)
def _scenarios(path: Path) -> tuple[TruckScenario, ...]:
    d = _loadmat(path)
    campuses = _campuses(path)
    out = []
    for i, s in enumerate(np.atleast_1d(_need(d, "scenario", path))):
        cond = tuple(int(c) for c in _ints(_need(s, "condition", path), f"scenario {i + 1}'s condition", path))
        raw = _ints(_need(s, "path", path), f"scenario {i + 1}'s path", path)
        if len(cond) < 2 or not 1 <= cond[0] <= len(campuses):
            raise InputError("--data", str(path), f"scenario {i + 1} has condition {cond}: it should name one of "
                             f"the {len(campuses)} maps and a world")
        campus = campuses[cond[0] - 1]
        if not 1 <= cond[1] <= campus.n_worlds:
            raise InputError("--data", str(path), f"scenario {i + 1}: world {cond[1]} outside 1..{campus.n_worlds}")
        states = tuple(int(c) - 1 for c in raw)
        if not states or min(states) < 0 or max(states) >= campus.n_states:
            raise InputError("--data", str(path), f"scenario {i + 1}: path cells must be 1..{campus.n_states}")
        ok = campus.open_cells()
        if not all(ok[c] for c in states):
            raise InputError("--data", str(path), f"scenario {i + 1}: the path crosses the wall")
        out.append(TruckScenario(i + 1, campus, cond[1] - 1, states,
                                 _flag(_need(s, "finished", path), f"scenario {i + 1}'s finished", path),
                                 _flag(_need(s, "irrational", path), f"scenario {i + 1}'s irrational", path), cond))
    return tuple(out)


def load(path) -> BakerData:
    """The data set at ``path`` (checked for ``stimuli.mat`` at once, the rest when first read)."""
    return BakerData(path)
