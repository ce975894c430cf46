"""ppl-publicself: Bayesian theory of mind for reinforcement-learning agents.

The PublicSelf model of Fukuchi et al. (HAI 2018) as a Pyro program. Importing the package
registers the gymnasium environment ``ppl_publicself/FruitField-v0``.
"""

import gymnasium as _gym

from ._version import __version__
from .errors import ConfigError, EpisodeError, InputError, ScenarioError
from .world import (ENV_ID, Episode, FruitFieldEnv, ObserverArea, Scenario, WorldConfig, random_scenario,
                    replay, rollout)

if ENV_ID not in _gym.registry:
    # gymnasium's TimeLimit at the world's default step limit (``spec.max_episode_steps``); the
    # environment truncates at its own ``config.max_steps`` too, so built directly it keeps it. For
    # another limit through gym.make pass both: gym.make(ENV_ID, max_steps=n, max_episode_steps=n)
    _gym.register(id=ENV_ID, entry_point="ppl_publicself.world.env:FruitFieldEnv",
                  max_episode_steps=WorldConfig().max_steps)

__all__ = [
    "__version__",
    "ENV_ID", "FruitFieldEnv", "WorldConfig", "ObserverArea", "Scenario", "random_scenario",
    "Episode", "rollout", "replay",
    "InputError", "ScenarioError", "EpisodeError", "ConfigError",
]
