"""What each subject observes of an episode: the data a theory-of-mind model conditions on.

A subject never gets more than its perspective allows, and never anything before it has it:
every per-step row ``t`` of an :class:`Evidence` is a function of the episode up to step ``t``
(the poses ``0 .. t + 1``, the actions ``0 .. t`` and the actor's views ``0 .. t``) alone, so a
posterior at ``t`` cannot change when the episode is cut after ``t``.

* ``privateself`` (the actor, introspecting): its own poses, actions and views; every fruit's
  cell, which matters only once the fruit enters the actor's true cone.
* ``btom`` (the observer): the actor's pose and actions only while the actor is inside the
  observer's area, and the fruits inside that area (which it sees from the start).
* ``publicself`` (the actor, modelling the observer): the same witnessing rule as ``btom`` (the
  actor knows the observer's area and its own pose). The layout starts unknown to the actor; at
  each step ``t`` its own view ``o_t`` enters as evidence (``view_factor[t]``): a fruit it sees
  inside the observer's area is where it is, a fruit it sees outside is "somewhere outside" (the
  simulated observer is never told where), and cells it looks at without a fruit are empty.
  Cells outside the area enter only through how much of the outside the actor has checked, never
  cell by cell, so nothing that only the actor knows leaks into what the observer attributes.

An :class:`Evidence` is built once per (episode, perspective) and is plain tensors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from .._plugins import installed
from ..errors import InputError
from ..world import geometry
from ..world.config import ObserverArea, WorldConfig
from ..world.physics import kinematics
from ..world.episode import Episode

__all__ = ["Evidence", "PERSPECTIVES", "Perspective", "build_evidence", "register_perspective", "get_perspective",
           "perspective_names"]

PERSPECTIVES = ("privateself", "btom", "publicself")  # the built-in perspectives

ENTRY_POINT_GROUP = "ppl_publicself.perspectives"


@dataclass(frozen=True)
class Perspective:
    """A subject's perspective from a few choices (the three built-ins are such choices):

    * ``actor``: when the subject sees the actor's pose and actions: ``"always"`` (the actor
      itself) or ``"in_area"`` (while the actor is inside the observer's area);
    * ``fruits``: what it knows of the layout: ``"all"`` (every fruit's cell from the start; a
      fruit matters once it enters the cone), ``"in_area"`` (the fruits inside the area from the
      start, the others somewhere outside on a free cell it cannot see) or ``"own_view"`` (nothing
      at the start; the actor's own view enters as evidence at the step it sees, PublicSelf);
    * ``cone``: the view cone the subject attributes to the actor: ``"true"`` or ``"assumed"``
      (the world's ``assumed_fov_deg`` and ``assumed_range``);
    * ``area``: the observer's area this subject reasons with (``None``: the world's), e.g. an
      observer who sees more of the field than the one in the episode.

    Register one under a name with :func:`register_perspective` (or a Python entry point in the
    group ``ppl_publicself.perspectives``); :func:`ppl_publicself.models.make` and
    ``publicself infer --model`` then take the name."""

    actor: str = "in_area"
    fruits: str = "in_area"
    cone: str = "assumed"
    area: ObserverArea | None = None
    description: str = ""

    def __post_init__(self):
        for name, allowed in (("actor", ("always", "in_area")), ("fruits", ("all", "in_area", "own_view")),
                              ("cone", ("true", "assumed"))):
            if getattr(self, name) not in allowed:
                raise InputError(name, getattr(self, name), f"use one of {', '.join(map(repr, allowed))}")
        if self.area is not None and not isinstance(self.area, ObserverArea):
            raise InputError("area", self.area, "an ObserverArea (e.g. ObserverArea(cols=(4, 20))) or None")
        if self.fruits == "own_view" and self.actor == "always":
            raise InputError("fruits", self.fruits, "'own_view' is the actor modelling an observer: use actor='in_area'")


_BUILT_IN = {
    "privateself": Perspective("always", "all", "true", description="the actor, introspecting"),
    "btom": Perspective("in_area", "in_area", "assumed", description="the observer"),
    "publicself": Perspective("in_area", "own_view", "assumed", description="the actor, modelling the observer"),
}
_REGISTERED: dict[str, Perspective] = {}


def register_perspective(name: str, perspective: Perspective) -> None:
    """Make ``perspective`` available under ``name`` (to :func:`ppl_publicself.models.make`, the
    engines, the whole-episode program and ``publicself infer --model``)."""
    if not isinstance(name, str) or not name.isidentifier():
        raise InputError("name", name, "a perspective name is an identifier, e.g. 'wide_btom'")
    if name in _BUILT_IN:
        raise InputError("name", name, f"{', '.join(_BUILT_IN)} are built in; choose another name")
    if not isinstance(perspective, Perspective):
        raise InputError("perspective", perspective, "a models.Perspective(actor=..., fruits=..., cone=..., area=...)")
    _REGISTERED[name] = perspective


def perspective_names() -> list[str]:
    """The built-in perspectives, then those registered or installed as entry points."""
    extra = sorted((set(_REGISTERED) | set(installed(ENTRY_POINT_GROUP))) - set(_BUILT_IN))
    return list(_BUILT_IN) + extra


def get_perspective(name: str) -> Perspective:
    """The :class:`Perspective` called ``name`` (an entry point is loaded on first use)."""
    if name in _BUILT_IN:
        return _BUILT_IN[name]
    if name not in _REGISTERED:
        eps = installed(ENTRY_POINT_GROUP) if isinstance(name, str) else {}
        if name not in eps:
            raise InputError("perspective", name, f"use one of {', '.join(perspective_names())}, or register one "
                             "(models.register_perspective)")
        obj = eps[name].load()
        obj = obj() if callable(obj) and not isinstance(obj, Perspective) else obj
        register_perspective(name, obj)
    return _REGISTERED[name]


@dataclass(frozen=True)
class Evidence:
    """The observations one subject has of one episode (``T`` actions, ``F`` fruits, ``C`` cells).

    Rows indexed by ``t`` depend on the episode up to step ``t`` only (see the module docstring).
    """

    perspective: str
    config: WorldConfig
    poses: torch.Tensor
    """(T, 3) the actor's pose before each action (rows of unwitnessed steps are never read)."""
    velocities: torch.Tensor
    """(T, 2) the actor's velocity before each action."""
    actions: torch.Tensor
    """(T,) the actions (long)."""
    witnessed: torch.Tensor
    """(T,) bool: the subject sees the actor's pose at step ``t``."""
    action_observed: torch.Tensor
    """(T,) bool: the subject sees action ``t`` (witnessed at ``t`` and at ``t + 1``)."""
    reentry_side: torch.Tensor
    """(T,) long: at a step where the actor comes back into view after being unseen, the side it
    was away on (0 left of the area, 1 right of it), else -1."""
    kinds: torch.Tensor
    """(F,) fruit kinds (0 apple, 1 pear), scenario order."""
    cell_prior: torch.Tensor
    """(F, C) the subject's prior over each fruit's cell before step 0 (a point mass where the
    subject knows the cell from the start)."""
    view_factor: torch.Tensor
    """(T, F, C) the likelihood of the subject's own observation at step ``t`` as a function of
    the fruit's cell (all ones where the subject learns nothing new about the layout at ``t``)."""
    cells_xy: torch.Tensor
    """(C, 2) cell centres."""
    observer_visible_cell: torch.Tensor
    """(C,) bool: cells the subject's observer sees (inside the area; every cell for privateself)."""
    side_of_cell: torch.Tensor
    """(C,) long: -1 inside the area, 0 left of it, 1 right of it."""
    cone_fov: float
    cone_range: float
    walls: torch.Tensor
    exit_actions: torch.Tensor | None = None
    """(T, 5) bool: at a step ``t`` where the subject sees the actor leave its sight (witnessed at
    ``t``, not at ``t + 1``), the actions that take the actor out of the observer's area from the
    pose and velocity it sees at ``t`` (through the observer's model of the actor's motion,
    :func:`predicted_positions`); all five if that model predicts none; all False elsewhere."""
    entry_actions: torch.Tensor | None = None
    """(T, 5) bool: at a step ``t`` where the actor comes back into the subject's sight (witnessed
    at ``t``, not at ``t - 1``, ``t > 0``), the actions ``a_{t-1}`` that could have brought it in:
    those whose predecessor pose (:attr:`entry_poses`, the motion model run backwards from the
    pose and velocity seen at ``t``) lies outside the area; all False elsewhere. (An entry by the
    episode's last action, seen only at the final pose, has no step of its own and is not used.)"""
    entry_poses: torch.Tensor | None = None
    """(T, 5, 3) the predecessor pose of each entry action (rows of other steps are zeros)."""
    entry_velocities: torch.Tensor | None = None
    """(T, 5, 2) the predecessor velocity of each entry action."""
    away_looks: torch.Tensor | None = None
    """(T, C) at a re-entry step, how many of the poses the observer imagines for the actor
    while it was unseen (:func:`imagined_away_poses`) have each cell outside the observer's area
    in their (assumed) cone; zeros elsewhere and inside the area."""

    @property
    def n_steps(self) -> int:
        return int(self.actions.shape[0])

    @property
    def n_fruits(self) -> int:
        return int(self.kinds.shape[0])

    @property
    def revealed(self) -> torch.Tensor:
        """(F,) bool: fruits whose cell the subject knows from the start."""
        return (self.cell_prior == 1.0).any(-1)


def _cell_index(config: WorldConfig, rc) -> int:
    return int(rc[0]) * config.cols + int(rc[1])


def build_evidence(episode: Episode, perspective: str, config: WorldConfig | None = None) -> Evidence:
    """Extract what ``perspective`` observes of ``episode`` (see the module docstring)."""
    view = get_perspective(perspective)
    cfg = _checked_world(episode, config)
    T = len(episode.actions)
    all_poses = episode.poses
    poses, vel = all_poses[:T], episode.velocities[:T]
    in_area = episode.flags("observer_sees_actor")
    sc = episode.scenario
    kinds = np.array([f.kind_index for f in sc.fruits])
    true_cells = np.array([_cell_index(cfg, f.cell) for f in sc.fruits], dtype=int)
    cells_xy = cfg.cell_centers().reshape(-1, 2)
    if view.area is not None:  # the subject reasons with another observer's area
        try:
            area_cfg = cfg.replace(observer_area=view.area)
        except InputError as e:
            raise InputError(f"{perspective}.area", view.area, f"does not fit this world: {e.hint}") from None
        in_area = np.asarray(geometry.in_area(all_poses[:, :2], area_cfg.area_bounds()), bool)
    else:
        area_cfg = cfg
    bx0 = area_cfg.area_bounds()[0]
    inside = np.asarray(geometry.in_area(cells_xy, area_cfg.area_bounds()), bool)
    side = np.where(inside, -1, np.where(cells_xy[:, 0] < bx0, 0, 1))
    if view.actor == "always":
        witnessed, observed = np.ones(T, bool), np.ones(T, bool)
    else:
        witnessed, observed = in_area[:T].copy(), in_area[:T] & in_area[1:T + 1]
    fov, rng_ = (cfg.true_fov, cfg.view_range) if view.cone == "true" else (cfg.assumed_fov, cfg.assumed_view_range)
    free = np.ones(len(cells_xy), bool)
    free[_cell_index(cfg, sc.actor_cell)] = False
    prior, factor, obs_cell = _layout(view, cfg, episode, T, cells_xy, inside, free, true_cells)
    edges = _edges(cfg, view, poses, vel, in_area, witnessed, area_cfg.area_bounds(), cells_xy, fov, rng_, inside)
    f64 = torch.float64
    return Evidence(
        perspective=perspective, config=cfg,
        poses=torch.tensor(poses, dtype=f64), velocities=torch.tensor(vel, dtype=f64),
        actions=torch.tensor(episode.actions, dtype=torch.long),
        witnessed=torch.tensor(witnessed), action_observed=torch.tensor(observed),
        reentry_side=torch.tensor(edges["reentry"], dtype=torch.long),
        kinds=torch.tensor(kinds, dtype=torch.long), cell_prior=torch.tensor(prior, dtype=f64),
        view_factor=torch.tensor(factor, dtype=f64),
        cells_xy=torch.tensor(cells_xy, dtype=f64), observer_visible_cell=torch.tensor(obs_cell),
        side_of_cell=torch.tensor(side, dtype=torch.long), cone_fov=float(fov), cone_range=float(rng_),
        walls=torch.tensor(cfg.wall_array(), dtype=f64).reshape(-1, 2, 2),
        exit_actions=torch.tensor(edges["exit"]), entry_actions=torch.tensor(edges["entry"]),
        entry_poses=torch.tensor(edges["entry_poses"], dtype=f64),
        entry_velocities=torch.tensor(edges["entry_velocities"], dtype=f64),
        away_looks=torch.tensor(edges["looks"], dtype=f64),
    )


def _checked_world(episode, config: WorldConfig | None) -> WorldConfig:
    """The episode's world settings, refused where they differ from the model's or the episode
    has no actions."""
    if not isinstance(episode, Episode):
        raise InputError("episode", type(episode).__name__, "pass an Episode (ppl_publicself.Episode.load(path))")
    cfg = episode.config
    if config is not None and config.to_dict() != cfg.to_dict():
        diff = sorted(k for k, v in config.to_dict().items() if cfg.to_dict().get(k) != v)
        raise InputError("world", {k: cfg.to_dict()[k] for k in diff},
                         f"the episode comes from other world settings than the model's ({', '.join(diff)} differ); "
                         "build the model with the episode's settings (config=episode.config) or re-simulate the episode")
    if len(episode.actions) == 0:
        raise InputError("actions", [], "the episode has no actions to infer an intention from")
    return cfg


def _layout(view: Perspective, cfg, episode, T: int, cells_xy, inside, free, true_cells):
    """What the subject knows of the layout: each fruit's cell prior (F, C), the view factor of its
    own view per step (T, F, C) and the cells it can see itself (C,)."""
    F, C = len(true_cells), len(cells_xy)
    prior = np.zeros((F, C))
    factor = np.ones((T, F, C))
    if view.fruits == "all":
        prior[np.arange(F), true_cells] = 1.0  # the actor's own world: a fruit matters once it enters its cone
        return prior, factor, np.ones(C, bool)
    if view.fruits == "in_area":
        # the observer sees its area from the start: fruits there are where they are; the
        # others are somewhere outside, on any free cell it cannot see
        fruit_inside = inside[true_cells]
        taken = ~free
        taken[true_cells[fruit_inside]] = True
        outside_free = ~inside & ~taken
        for f in range(F):
            if fruit_inside[f]:
                prior[f, true_cells[f]] = 1.0
            elif outside_free.any():
                prior[f, outside_free] = 1.0 / outside_free.sum()
            else:
                prior[f, ~taken] = 1.0 / max((~taken).sum(), 1)
        return prior, factor, inside
    prior[:, free] = 1.0 / free.sum()  # own_view
    return prior, _publicself_view_factors(cfg, episode, T, cells_xy, inside, free, true_cells), inside


def _edges(cfg, view: Perspective, poses, vel, in_area, witnessed, bounds, cells_xy, fov, rng_, inside) -> dict:
    """Per step, what the subject sees at the edges of its sight: the side the actor comes back
    from (``reentry``, -1 where it does not), the actions that take it out of sight (``exit``)
    and those that bring it back with the poses they start from (``entry``, ``entry_poses``,
    ``entry_velocities``), and how often the imagined path while away looks at each cell (``looks``)."""
    T, C = len(poses), len(cells_xy)
    bx0, bx1 = bounds[0], bounds[1]
    out = {"reentry": np.full(T, -1), "exit": np.zeros((T, 5), bool), "entry": np.zeros((T, 5), bool),
           "entry_poses": np.zeros((T, 5, 3)), "entry_velocities": np.zeros((T, 5, 2)), "looks": np.zeros((T, C))}
    last_side = None
    last_seen = None  # the last step at which the subject saw the actor
    outside = ~inside
    for t in range(T):
        if witnessed[t] and t > 0 and not witnessed[t - 1]:
            # back in view after being unseen (or first seen after starting unseen): the side it
            # was away on (where it was last seen, else where it comes from)
            out["reentry"][t] = last_side if last_side is not None else int(poses[t, 0] >= (bx0 + bx1) / 2)
            pre_p, pre_v = predecessor_poses(cfg, poses[t], vel[t])
            out["entry_poses"][t], out["entry_velocities"][t] = pre_p, pre_v
            out["entry"][t] = ~np.asarray(geometry.in_area(pre_p[:, :2], bounds), bool)
            back = imagined_away_poses(cfg, None if last_seen is None else (poses[last_seen], vel[last_seen]),
                                       (poses[t], vel[t]), t - (last_seen if last_seen is not None else -1))
            if len(back):
                seen = np.asarray(geometry.visible(back[:, None, :2], back[:, None, 2], cells_xy[None], fov, rng_,
                                                   cfg.wall_array()), bool)
                out["looks"][t] = (seen & outside[None]).sum(0)
        if witnessed[t] and not witnessed_next(in_area, view, t):
            nxt = predicted_positions(cfg, poses[t], vel[t])
            gone = ~np.asarray(geometry.in_area(nxt, bounds), bool)
            out["exit"][t] = gone if gone.any() else True
        if witnessed[t]:
            last_side = int(poses[t, 0] >= (bx0 + bx1) / 2)
            last_seen = t
    return out


def witnessed_next(in_area, view: Perspective, t: int) -> bool:
    """Whether the subject sees the actor at ``t + 1`` (always, for a subject that always sees it)."""
    return True if view.actor == "always" else bool(in_area[t + 1])


def _push(cfg: WorldConfig, heading: float) -> np.ndarray:
    """(5, 2) what each action adds to the kept velocity (the world's :func:`~ppl_publicself.world.physics.kinematics`
    from rest): ``(1 - inertia)`` times the forward or backward speed along the heading for the
    moves, nothing for turns and doing nothing."""
    return np.array([kinematics(cfg, heading, (0.0, 0.0), a)[:2] for a in range(5)])


def predicted_positions(cfg: WorldConfig, pose, velocity) -> np.ndarray:
    """(5, 2) where the actor is one step later after each action, in the observer's model of its
    motion: the world's kinematics (:func:`~ppl_publicself.world.physics.kinematics`) without walls
    or contacts (the actor moves by the velocity the action sets for one step; a turn changes the
    heading only)."""
    v = np.array([kinematics(cfg, float(pose[2]), np.asarray(velocity, float), a)[:2] for a in range(5)])
    return np.asarray(pose[:2], float)[None, :] + v


def predecessor_poses(cfg: WorldConfig, pose, velocity) -> tuple[np.ndarray, np.ndarray]:
    """The motion model of :func:`predicted_positions` run backwards: for each action, the pose
    (5, 3) and velocity (5, 2) one step before that lead to ``pose`` with ``velocity`` after it
    (a turn undone on the heading; the move undone on the position: ``v_before = (v_after -
    push) / inertia``, position minus ``v_after``). With no inertia the velocity before is unknown
    and taken as zero."""
    pose = np.asarray(pose, float)
    v_after = np.asarray(velocity, float)
    turn = np.radians(cfg.turn_deg)
    heads = np.array([pose[2], pose[2], pose[2] + turn, pose[2] - turn, pose[2]])
    heads = np.remainder(heads + np.pi, 2 * np.pi) - np.pi
    out_p = np.zeros((5, 3))
    out_v = np.zeros((5, 2))
    pushes = _push(cfg, float(pose[2]))
    for a in range(5):
        out_v[a] = (v_after - pushes[a]) / cfg.inertia if cfg.inertia > 0 else 0.0
        out_p[a, :2] = pose[:2] - v_after
        out_p[a, 2] = heads[a]
    return out_p, out_v


def imagined_away_poses(cfg: WorldConfig, left, back, gap: int) -> np.ndarray:
    """(M, 3) the poses the observer imagines for the actor at the ``gap - 1`` steps it was unseen,
    from the pose and velocity ``left`` it last saw (``None`` when it never saw the actor before)
    and those ``back`` it sees on its return: an out-and-back path. For the first half of the
    unseen steps the actor keeps going the way it left (its heading, and forward or backward as
    its velocity went, at the world's top speed for that direction); for the second half it is on
    its way back, already with the heading it comes back with, at the matching distances before
    the pose where it reappears. Looking far to one side thus takes facing it and time: an actor
    that backs out facing the area and comes straight back has looked at nothing outside."""
    n = max(int(gap) - 1, 0)
    if n == 0:
        return np.zeros((0, 3))

    def stride(pose, vel):
        h = float(pose[2])
        d = np.array([np.cos(h), np.sin(h)])
        return d * cfg.speed if float(np.dot(vel, d)) >= 0.0 else -d * cfg.backward_speed

    n1 = (n + 1) // 2 if left is not None else 0
    n2 = n - n1
    out = []
    if n1:
        p, v = np.asarray(left[0], float), np.asarray(left[1], float)
        s = stride(p, v)
        out += [np.array([*(p[:2] + (k + 1) * s), p[2]]) for k in range(n1)]
    if n2:
        p, v = np.asarray(back[0], float), np.asarray(back[1], float)
        s = stride(p, v)
        out += [np.array([*(p[:2] - k * s), p[2]]) for k in range(n2, 0, -1)]
    fx, fy = cfg.cols, cfg.rows
    arr = np.array(out)
    arr[:, 0] = np.clip(arr[:, 0], cfg.actor_radius, fx - cfg.actor_radius)  # the border stops it
    arr[:, 1] = np.clip(arr[:, 1], cfg.actor_radius, fy - cfg.actor_radius)
    return arr


def _publicself_view_factors(cfg, episode, T, cells_xy, inside, free, true_cells) -> np.ndarray:
    """``(T, F, C)``: the likelihood of the actor's own view at step ``t`` given each fruit's cell.

    The actor's layer of the layout is: each fruit on one free inside cell, or "outside"; given
    outside, the simulated observer's prior spreads it over the free outside cells (it does not
    know what the actor saw there). So, at step ``t``, with ``V_t`` the cells in the actor's true
    cone and ``U_t`` the free outside cells not looked at by ``t``:

    * a fruit seen inside at ``c``: 1 at ``c``, 0 elsewhere (its first sighting; 1 after that);
    * a fruit seen outside: 0 inside, ``1 / |U_{t-1}|`` outside (the chance of being found where
      it was, given outside and not found before); 1 after that;
    * a fruit not seen (yet): 0 on inside cells of ``V_t``, 1 on other inside cells, and
      ``|U_t| / |U_{t-1}|`` on outside cells (the chance of still not being found outside).

    Row ``t`` reads the poses and flags up to ``t`` only.
    """
    poses = episode.poses
    sees = episode.flags("actor_sees")
    F = len(true_cells)
    C = cells_xy.shape[0]
    looks = np.asarray(geometry.visible(poses[:T, None, :2], poses[:T, None, 2], cells_xy[None], cfg.true_fov,
                                        cfg.view_range, cfg.wall_array()), bool)  # (T, C)
    # a fruit the actor sees marks its cell as looked at; the recorded flags are the truth
    for t in range(T):
        looks[t, true_cells[sees[t]]] = True
    factor = np.ones((T, F, C))
    outside_free = ~inside & free
    unlooked = outside_free.copy()
    found = np.zeros(F, bool)
    for t in range(T):
        before = unlooked.sum()
        unlooked = unlooked & ~looks[t]
        after = unlooked.sum()
        for f in range(F):
            if found[f]:
                continue
            if sees[t, f]:
                found[f] = True
                c = true_cells[f]
                if inside[c]:
                    factor[t, f] = 0.0
                    factor[t, f, c] = 1.0
                else:
                    factor[t, f, inside] = 0.0
                    factor[t, f, ~inside] = 1.0 / max(before, 1)
            else:
                factor[t, f, inside & looks[t]] = 0.0
                factor[t, f, ~inside] = after / before if before > 0 else 1.0
    factor[:, :, ~free] = 0.0
    return factor
