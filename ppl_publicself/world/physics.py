"""The fruit field's physics on pymunk: one actor, walls, fruits, and what the actor sees.

The actor is a dynamic circle driven through a kinematic *control body* joined to it by a
``PivotJoint`` with zero bias and a bounded force (pymunk's top-down "tank" pattern): each step
sets the control body's velocity and the joint drags the actor along, while wall contacts, which
are solved in the same iterations, stop it. Setting the actor's velocity directly would let it
tunnel through walls. The actor's moment of inertia is infinite and its heading is set by the
turn actions alone, so headings are exact multiples of the turn rate from the start.

A fresh :class:`Simulator` built from the same scenario and fed the same actions reproduces every
pose bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymunk

from ..errors import InputError
from . import geometry
from .config import BACKWARD, FORWARD, TURN_CCW, TURN_CW, WorldConfig
from .scenario import Scenario

__all__ = ["Simulator", "Visibility", "first_person_image", "kinematics", "N_CHANNELS", "CHANNELS"]

#: Channels of the first-person image strip.
CHANNELS = ("apple", "pear", "wall", "depth")
N_CHANNELS = len(CHANNELS)

_PIVOT_MAX_FORCE = 40.0  # enough to reach any target velocity in one substep, too little to push through a wall
_BORDER_THICKNESS = 0.5
_INTERIOR_WALL_RADIUS = 0.05


@dataclass(frozen=True)
class Visibility:
    """Who sees what at one instant. Arrays are indexed by fruit (scenario order)."""

    actor_sees: np.ndarray
    """Fruits in the actor's true view cone, not behind a wall."""
    observer_sees_actor: bool
    """The actor's centre is inside the observer's area."""
    observer_sees_fruit: np.ndarray
    """Fruits inside the observer's area."""
    attributed_sees: np.ndarray
    """Fruits the observer can see the actor see: actor and fruit inside the area and the fruit in
    the observer's *assumed* cone of the actor (``assumed_fov_deg``, ``assumed_range``)."""


def first_person_image(depth: np.ndarray, hit: np.ndarray, view_range: float) -> np.ndarray:
    """Pack ray-cast results into the ``(4, n_rays)`` float32 image strip.

    Channels: apple, pear, wall (one-hot of what the ray hits first) and depth (distance over the
    view range; 1 when nothing is within range).
    """
    img = np.zeros((N_CHANNELS,) + depth.shape, dtype=np.float32)
    img[0] = hit == geometry.HIT_APPLE
    img[1] = hit == geometry.HIT_PEAR
    img[2] = hit == geometry.HIT_WALL
    img[3] = depth / view_range
    return img



def kinematics(cfg: WorldConfig, heading: float, velocity, action: int) -> tuple[float, float, float]:
    """The actor's kinematics for one step, before walls and contacts: the velocity ``action``
    sets (``inertia`` times the kept ``velocity`` plus, for a move, ``1 - inertia`` times the
    forward or backward speed along ``heading``) and the heading after it (a turn changes only
    the heading). The simulator steps with it; the observer's model of the actor's motion
    (:func:`ppl_publicself.models.evidence.predicted_positions`) is this without walls."""
    k = cfg.inertia
    vx, vy = velocity
    c, s = math.cos(heading), math.sin(heading)
    tx, ty = k * vx, k * vy
    if action == FORWARD:
        tx += (1.0 - k) * cfg.speed * c
        ty += (1.0 - k) * cfg.speed * s
    elif action == BACKWARD:
        tx -= (1.0 - k) * cfg.backward_speed * c
        ty -= (1.0 - k) * cfg.backward_speed * s
    elif action == TURN_CW:
        heading = math.remainder(heading - math.radians(cfg.turn_deg), math.tau)
    elif action == TURN_CCW:
        heading = math.remainder(heading + math.radians(cfg.turn_deg), math.tau)
    return tx, ty, heading


class Simulator:
    """Stateful physics of one episode. ``step(action)`` advances one environment step."""

    def __init__(self, scenario: Scenario, config: WorldConfig | None = None):
        self.config = scenario.world_config(config)
        self.scenario = scenario
        cfg = self.config
        self.fruit_xy = scenario.fruit_xy()
        self.fruit_kinds = scenario.fruit_kinds()
        self._walls = cfg.wall_array()
        self._segments = np.concatenate([cfg.border_array(), self._walls], axis=0)
        self._area = cfg.area_bounds()

        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        space.collision_slop = 0.002  # metre-scale units: the default (0.1) would let the actor sink into walls
        space.iterations = 20
        w, h, b = float(cfg.cols), float(cfg.rows), _BORDER_THICKNESS
        borders = [((-b, -b), (w + b, -b)), ((w + b, -b), (w + b, h + b)),
                   ((w + b, h + b), (-b, h + b)), ((-b, h + b), (-b, -b))]
        for a, c in borders:
            seg = pymunk.Segment(space.static_body, a, c, b)
            seg.friction, seg.elasticity = 0.0, 0.0
            space.add(seg)
        for (x0, y0), (x1, y1) in cfg.walls:
            seg = pymunk.Segment(space.static_body, (x0, y0), (x1, y1), _INTERIOR_WALL_RADIUS)
            seg.friction, seg.elasticity = 0.0, 0.0
            space.add(seg)

        self.body = pymunk.Body(1.0, float("inf"))
        self.body.position = scenario.actor_xy
        shape = pymunk.Circle(self.body, cfg.actor_radius)
        shape.friction, shape.elasticity = 0.0, 0.0
        self.control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self.control.position = scenario.actor_xy
        pivot = pymunk.PivotJoint(self.control, self.body, (0.0, 0.0), (0.0, 0.0))
        pivot.max_bias = 0.0
        pivot.max_force = _PIVOT_MAX_FORCE
        space.add(self.body, shape, self.control, pivot)
        self.space = space

        self.heading = math.remainder(scenario.heading, math.tau)
        self.t = 0
        self.touched: int | None = None
        self.memory = np.zeros(len(self.fruit_xy), dtype=bool)
        self.memory |= self.visibility().actor_sees

    # ------------------------------------------------------------------ state
    @property
    def position(self) -> tuple[float, float]:
        p = self.body.position
        return (float(p.x), float(p.y))

    @property
    def velocity(self) -> tuple[float, float]:
        v = self.body.velocity
        return (float(v.x), float(v.y))

    @property
    def pose(self) -> tuple[float, float, float]:
        """``(x, y, heading)`` with the heading in radians in ``[-pi, pi]``."""
        x, y = self.position
        return (x, y, self.heading)

    @property
    def done(self) -> bool:
        return self.touched is not None

    # ------------------------------------------------------------------ dynamics
    def step(self, action: int) -> int | None:
        """Apply one action; returns the index of the fruit touched during the step, if any."""
        if self.touched is not None:
            raise RuntimeError("the episode has ended (a fruit was touched); start a new Simulator")
        if not isinstance(action, (int, np.integer)) or isinstance(action, bool) or not 0 <= int(action) <= 4:
            raise InputError("action", action, "actions are integers 0..4 (forward, backward, turn_cw, turn_ccw, noop)")
        cfg = self.config
        tx, ty, self.heading = kinematics(cfg, self.heading, self.velocity, int(action))
        self.control.position = self.body.position
        self.control.velocity = (tx, ty)
        dt = 1.0 / cfg.substeps
        reach = cfg.actor_radius + cfg.fruit_radius
        for _ in range(cfg.substeps):
            self.space.step(dt)
            if len(self.fruit_xy):
                d = np.hypot(*(self.fruit_xy - np.array(self.position)).T)
                i = int(np.argmin(d))
                if d[i] <= reach:
                    self.touched = i
                    break
        self.t += 1
        self.memory |= self.visibility().actor_sees
        return self.touched

    # ------------------------------------------------------------------ perception
    def visibility(self) -> Visibility:
        cfg = self.config
        x, y, h = self.pose
        origin = np.array([x, y])
        actor_sees = geometry.visible(origin, h, self.fruit_xy, cfg.true_fov, cfg.view_range, self._walls)
        obs_actor = bool(geometry.in_area(origin, self._area))
        obs_fruit = geometry.in_area(self.fruit_xy, self._area)
        assumed = geometry.visible(origin, h, self.fruit_xy, cfg.assumed_fov, cfg.assumed_view_range, self._walls)
        return Visibility(np.asarray(actor_sees, bool), obs_actor, np.asarray(obs_fruit, bool),
                          np.asarray(assumed & obs_fruit & obs_actor, bool))

    def rays(self) -> tuple[np.ndarray, np.ndarray]:
        """Depth and hit code of each first-person ray (see :func:`geometry.cast_rays`)."""
        cfg = self.config
        x, y, h = self.pose
        return geometry.cast_rays(np.array([x, y]), h, cfg.true_fov, cfg.n_rays, cfg.view_range,
                                  self._segments, self.fruit_xy, self.fruit_kinds, cfg.fruit_radius)

    def observation(self) -> np.ndarray:
        """The first-person image strip, ``(4, n_rays)`` float32 in ``[0, 1]``."""
        depth, hit = self.rays()
        return first_person_image(depth, hit, self.config.view_range)
