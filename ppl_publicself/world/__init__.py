"""What happens: the fruit field, its physics, who sees what, scenarios and episodes."""

from . import geometry
from .config import ACTIONS, FRUIT_KINDS, ObserverArea, WorldConfig
from .env import ENV_ID, FruitFieldEnv
from .episode import Episode, episode_schema, replay, rollout
from .physics import CHANNELS, Simulator, Visibility
from .scenario import Fruit, Scenario, random_scenario

__all__ = [
    "ACTIONS", "FRUIT_KINDS", "CHANNELS", "ENV_ID",
    "WorldConfig", "ObserverArea", "Fruit", "Scenario", "random_scenario",
    "Simulator", "Visibility", "FruitFieldEnv",
    "Episode", "rollout", "replay", "episode_schema", "geometry",
]
