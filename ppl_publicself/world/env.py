"""The gymnasium environment ``ppl_publicself/FruitField-v0``."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..errors import InputError
from .config import FRUIT_KINDS, WorldConfig
from .physics import N_CHANNELS, Simulator
from .scenario import Scenario, random_scenario

__all__ = ["FruitFieldEnv", "ENV_ID"]

ENV_ID = "ppl_publicself/FruitField-v0"


class FruitFieldEnv(gym.Env):
    """
    ## Description
    The fruit field of Fukuchi et al. (HAI 2018): a walled field of 7 x 25 unit cells with two
    apples and two pears at cell centres and an actor, a circle with a heading and inertia, that
    sees through a first-person camera. An observer watches a fixed area in the centre of the
    field (by default the middle third of the columns); it sees fruits inside that area and the
    actor only while the actor is inside it. The actor wants fruits of its ``target`` kind.

    ## Action Space
    ``Discrete(5)``:

    | Num | Action                    |
    |-----|---------------------------|
    | 0   | move forward              |
    | 1   | move backward             |
    | 2   | turn clockwise            |
    | 3   | turn counterclockwise     |
    | 4   | do nothing                |

    Moving blends the velocity toward the top speed along the heading (``inertia`` of it is kept);
    turning and doing nothing let the velocity decay by ``inertia``. A turn changes the heading by
    ``turn_deg``.

    ## Observation Space
    The first-person image strip flattened channel-major, ``Box(0, 1, (4 * n_rays,), float32)``
    (``obs.reshape(4, n_rays)`` gives the strip back; a 1-D vector is what stable-baselines3's
    MLP policies and frame stacking expect). Rays run left to right across the angle of view.

    | Channel | Name  | Meaning                                                   |
    |---------|-------|-----------------------------------------------------------|
    | 0       | apple | 1 where the ray's first hit is an apple                   |
    | 1       | pear  | 1 where the ray's first hit is a pear                     |
    | 2       | wall  | 1 where the ray's first hit is a wall                     |
    | 3       | depth | distance of the first hit over the view range (1: none)   |

    ``info`` carries ``pose`` (x, y, heading in radians), ``velocity``, ``fruit_xy``, ``fruit_kinds``,
    the actor's ``memory`` (fruits it has seen so far), and the visibility flags ``actor_sees``,
    ``observer_sees_actor``, ``observer_sees_fruit`` and ``attributed_sees`` (fruits the observer
    can see the actor see), plus ``touched`` (index of the fruit touched, or ``None``) and ``t``.

    ## Rewards
    ``reward_target`` (+1.5) for touching a fruit of the target kind, ``reward_other`` (-1.5) for
    touching the other kind, ``step_cost`` (-0.002) for every other step.

    ## Starting State
    A random scenario drawn from the environment's seeded generator: fruits at distinct random
    cells, the actor at a free cell with a random whole-degree heading, at rest. Pass
    ``options={"scenario": ...}`` to ``reset`` (or ``scenario=`` to the constructor) for a fixed one.

    ## Episode End
    Terminated when the actor touches a fruit. Truncated after ``max_steps`` steps (default 200).

    ## Arguments
    ```python
    gymnasium.make("ppl_publicself/FruitField-v0", target="apple", config=None, scenario=None,
                   render_mode=None, max_steps=None)
    ```
    * ``target``: ``"apple"`` or ``"pear"``, the kind that earns ``reward_target``.
    * ``config``: a :class:`~ppl_publicself.world.WorldConfig` (field size, speeds, view cone,
      observer area, assumed cone, walls, rewards).
    * ``scenario``: a :class:`~ppl_publicself.world.Scenario` (or its dict) used at every reset.
    * ``render_mode``: ``"rgb_array"`` gives a bird's-eye view with the fruits, the actor's cone
      and the observer's area.
    * ``max_steps``: overrides ``config.max_steps``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 8}

    def __init__(self, target: str = "apple", config: WorldConfig | None = None,
                 scenario: Scenario | dict | None = None, render_mode: str | None = None,
                 max_steps: int | None = None):
        if target not in FRUIT_KINDS:
            raise InputError("target", target, "use 'apple' or 'pear'")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise InputError("render_mode", render_mode, "use None or 'rgb_array'")
        self.config = config or WorldConfig()
        if max_steps is not None:
            self.config = self.config.replace(max_steps=max_steps)
        self.target = target
        self.render_mode = render_mode
        self._fixed = self._as_scenario(scenario) if scenario is not None else None
        self.action_space = spaces.Discrete(5)
        self.observation_space = spaces.Box(0.0, 1.0, (N_CHANNELS * self.config.n_rays,), np.float32)
        self.sim: Simulator | None = None

    def _as_scenario(self, scenario) -> Scenario:
        if isinstance(scenario, Scenario):
            return scenario
        return Scenario.from_dict(scenario, self.config)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = options or {}
        if options.get("scenario") is not None:
            scenario = self._as_scenario(options["scenario"])
        elif self._fixed is not None:
            scenario = self._fixed
        else:
            scenario = random_scenario(self.np_random, self.config)
        self.sim = Simulator(scenario, self.config)
        self._return = 0.0
        return self.sim.observation().ravel(), self._info()

    def step(self, action):
        if self.sim is None:
            raise RuntimeError("call reset() before step()")
        if not self.action_space.contains(action):
            raise InputError("action", action, "actions are integers 0..4 (forward, backward, turn_cw, turn_ccw, noop)")
        cfg = self.sim.config
        touched = self.sim.step(int(action))
        terminated = touched is not None
        if terminated:
            kind = FRUIT_KINDS[self.sim.fruit_kinds[touched]]
            reward = cfg.reward_target if kind == self.target else cfg.reward_other
        else:
            reward = cfg.step_cost
        truncated = (not terminated) and self.sim.t >= cfg.max_steps
        return self.sim.observation().ravel(), float(reward), terminated, truncated, self._info()

    def _info(self) -> dict[str, Any]:
        sim = self.sim
        vis = sim.visibility()
        return {
            "t": sim.t,
            "pose": np.array(sim.pose),
            "velocity": np.array(sim.velocity),
            "fruit_xy": sim.fruit_xy.copy(),
            "fruit_kinds": tuple(FRUIT_KINDS[k] for k in sim.fruit_kinds),
            "memory": sim.memory.copy(),
            "actor_sees": vis.actor_sees,
            "observer_sees_actor": vis.observer_sees_actor,
            "observer_sees_fruit": vis.observer_sees_fruit,
            "attributed_sees": vis.attributed_sees,
            "touched": sim.touched,
        }

    def render(self):
        if self.render_mode != "rgb_array" or self.sim is None:
            return None
        from .render import birds_eye

        return birds_eye(self.sim.config, self.sim.scenario, self.sim.pose, memory=self.sim.memory)
