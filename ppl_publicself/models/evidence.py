"""What each subject observes of an episode: the data a theory-of-mind model conditions on.

A subject never gets more than its perspective allows:

* ``privateself`` (the actor, introspecting): its own poses, actions and views; the fruits it saw.
* ``btom`` (the observer): the actor's pose and actions only while the actor is inside the
  observer's area, and the fruits inside that area. Nothing else of the episode is read.
* ``publicself`` (the actor, modelling the observer): the same witnessing rule as ``btom`` (the
  actor knows the observer's area and its own pose), the fruits the actor saw by the end of the
  episode, and which cells it has looked at (a fruit it never saw is not in those cells).
  Fruits the actor saw *outside* the observer's area are not revealed to the simulated observer.

An :class:`Evidence` is built once per (episode, perspective) and is plain tensors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ..errors import InputError
from ..world import geometry
from ..world.config import WorldConfig
from ..world.episode import Episode

__all__ = ["Evidence", "PERSPECTIVES", "build_evidence"]

PERSPECTIVES = ("privateself", "btom", "publicself")


@dataclass(frozen=True)
class Evidence:
    """The observations one subject has of one episode (``T`` actions, ``F`` fruits, ``C`` cells)."""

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
    revealed: torch.Tensor
    """(F,) bool: the fruit's cell is known to the subject (index in ``cell``)."""
    cell: torch.Tensor
    """(F,) long: the revealed fruits' cells (-1 where latent)."""
    cell_prior: torch.Tensor
    """(F, C) prior over cells of each latent fruit (rows of revealed fruits are unused)."""
    cells_xy: torch.Tensor
    """(C, 2) cell centres."""
    observer_visible_cell: torch.Tensor
    """(C,) bool: cells the subject's observer sees (inside the area; every cell for privateself)."""
    side_of_cell: torch.Tensor
    """(C,) long: -1 inside the area, 0 left of it, 1 right of it."""
    cone_fov: float
    cone_range: float
    walls: torch.Tensor

    @property
    def n_steps(self) -> int:
        return int(self.actions.shape[0])

    @property
    def n_fruits(self) -> int:
        return int(self.kinds.shape[0])


def _cell_index(config: WorldConfig, rc) -> int:
    return int(rc[0]) * config.cols + int(rc[1])


def build_evidence(episode: Episode, perspective: str, config: WorldConfig | None = None) -> Evidence:
    """Extract what ``perspective`` observes of ``episode`` (see the module docstring)."""
    if perspective not in PERSPECTIVES:
        raise InputError("perspective", perspective, f"use one of {', '.join(PERSPECTIVES)}")
    if not isinstance(episode, Episode):
        raise InputError("episode", type(episode).__name__, "pass an Episode (ppl_publicself.Episode.load(path))")
    cfg = episode.config
    if config is not None and config.to_dict() != cfg.to_dict():
        diff = sorted(k for k, v in config.to_dict().items() if cfg.to_dict().get(k) != v)
        raise InputError("world", {k: cfg.to_dict()[k] for k in diff},
                         f"the episode comes from other world settings than the model's ({', '.join(diff)} differ); "
                         "build the model with the episode's settings (config=episode.config) or re-simulate the episode")
    T = len(episode.actions)
    if T == 0:
        raise InputError("actions", [], "the episode has no actions to infer an intention from")
    poses = episode.poses[:T]
    vel = episode.velocities[:T]
    in_area = episode.flags("observer_sees_actor")
    memory = episode.flags("memory")
    sc = episode.scenario
    F = len(sc.fruits)
    kinds = np.array([f.kind_index for f in sc.fruits])
    true_cells = np.array([_cell_index(cfg, f.cell) for f in sc.fruits])
    cells_xy = cfg.cell_centers().reshape(-1, 2)
    C = cells_xy.shape[0]
    bx0, bx1, by0, by1 = cfg.area_bounds()
    inside = np.asarray(geometry.in_area(cells_xy, cfg.area_bounds()), bool)
    side = np.where(inside, -1, np.where(cells_xy[:, 0] < bx0, 0, 1))
    actor_cell = _cell_index(cfg, sc.actor_cell)

    if perspective == "privateself":
        witnessed = np.ones(T, bool)
        observed = np.ones(T, bool)
        revealed = np.ones(F, bool)  # the actor's own world: only what enters its true cone matters
        prior = np.zeros((F, C))
        taken = np.zeros(C, bool)
        fov, rng_ = cfg.true_fov, cfg.view_range
        obs_cell = np.ones(C, bool)
    else:
        witnessed = in_area[:T].copy()
        observed = in_area[:T] & in_area[1:T + 1]
        fov, rng_ = cfg.assumed_fov, cfg.assumed_view_range
        obs_cell = inside
        fruit_inside = np.asarray(geometry.in_area(sc.fruit_xy(), cfg.area_bounds()), bool)
        if perspective == "btom":
            revealed = fruit_inside.copy()
        else:
            seen = memory[-1]
            revealed = seen & fruit_inside
        prior = np.zeros((F, C))
        taken = np.zeros(C, bool)
        taken[actor_cell] = True
        taken[true_cells[revealed]] = True
        outside_free = (~inside) & ~taken
        if perspective == "btom":
            for f in np.flatnonzero(~revealed):
                prior[f, outside_free] = 1.0 / outside_free.sum()
        else:
            looked = _looked_cells(cfg, episode.poses, cells_xy)
            seen = memory[-1]
            # cells where the actor knows some fruit stands (seen fruits), or has looked and found none
            occupied = taken.copy()
            occupied[true_cells[seen]] = True
            unlooked = ~looked & ~occupied
            for f in np.flatnonzero(~revealed):
                if seen[f]:
                    # seen by the actor outside the area: the simulated observer does not know where
                    prior[f, outside_free] = 1.0 / outside_free.sum()
                else:
                    n_un = unlooked.sum()
                    p_in = (unlooked & inside).sum() / max(n_un, 1)
                    if (unlooked & inside).any():
                        prior[f, unlooked & inside] = p_in / (unlooked & inside).sum()
                    if outside_free.any():
                        prior[f, outside_free] += (1.0 - p_in) / outside_free.sum()
    for f in np.flatnonzero(~revealed):
        if not prior[f].sum() > 0:  # nowhere left to hide: any free cell
            free = ~taken
            prior[f, free] = 1.0 / max(free.sum(), 1)
        prior[f] /= prior[f].sum()
    reentry = np.full(T, -1)
    last_side = None
    for t in range(T):
        if witnessed[t] and t > 0 and not witnessed[t - 1]:
            reentry[t] = last_side if last_side is not None else int(poses[t, 0] >= (bx0 + bx1) / 2)
        if witnessed[t]:
            last_side = int(poses[t, 0] >= (bx0 + bx1) / 2)
    if not witnessed[0]:
        # the actor starts unseen: on first sight, it may have looked around on the side it comes from
        first = np.flatnonzero(witnessed)
        if len(first):
            reentry[first[0]] = int(poses[first[0], 0] >= (bx0 + bx1) / 2)
    cell = np.where(revealed, true_cells, -1)
    f64 = torch.float64
    return Evidence(
        perspective=perspective, config=cfg,
        poses=torch.tensor(poses, dtype=f64), velocities=torch.tensor(vel, dtype=f64),
        actions=torch.tensor(episode.actions, dtype=torch.long),
        witnessed=torch.tensor(witnessed), action_observed=torch.tensor(observed),
        reentry_side=torch.tensor(reentry, dtype=torch.long),
        kinds=torch.tensor(kinds, dtype=torch.long), revealed=torch.tensor(revealed),
        cell=torch.tensor(cell, dtype=torch.long), cell_prior=torch.tensor(prior, dtype=f64),
        cells_xy=torch.tensor(cells_xy, dtype=f64), observer_visible_cell=torch.tensor(obs_cell),
        side_of_cell=torch.tensor(side, dtype=torch.long), cone_fov=float(fov), cone_range=float(rng_),
        walls=torch.tensor(cfg.wall_array(), dtype=f64).reshape(-1, 2, 2),
    )


def _looked_cells(cfg: WorldConfig, poses: np.ndarray, cells_xy: np.ndarray) -> np.ndarray:
    """Cells whose centre was in the actor's true view at some step."""
    v = geometry.visible(poses[:, None, :2], poses[:, None, 2], cells_xy[None], cfg.true_fov, cfg.view_range,
                         cfg.wall_array())
    return np.asarray(v, bool).any(0)

