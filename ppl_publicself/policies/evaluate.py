"""Evaluating an actor policy on seeded random scenarios."""

from __future__ import annotations

from typing import Any

import numpy as np

from .._checks import whole
from ..errors import InputError
from ..world.config import FRUIT_KINDS, WorldConfig
from ..world.env import FruitFieldEnv
from ..world.scenario import random_scenario

__all__ = ["evaluate", "scenario_rng"]


def scenario_rng(seed: int, i: int) -> np.random.Generator:
    """The generator of evaluation scenario ``i`` under ``seed`` (also the policy's seed source)."""
    return np.random.default_rng([int(seed), int(i)])


def evaluate(policy, *, episodes: int = 500, seed: int = 0, target: str = "apple",
             config: WorldConfig | None = None, progress: bool = False) -> dict[str, Any]:
    """Roll ``policy`` out in ``episodes`` random scenarios (scenario ``i`` from ``[seed, i]``).

    Returns ``success_rate`` (a target touched first), ``wrong_rate`` (the other kind touched
    first), ``timeout_rate`` (step limit), ``median_steps`` (median length of the successful
    episodes; NaN if none) and ``episodes``.
    """
    episodes = whole("--episodes", episodes, "a positive number of episodes", lo=1)
    seed = whole("seed", seed, "a whole number >= 0", lo=0)
    if target not in FRUIT_KINDS:
        raise InputError("--target", target, "use 'apple' or 'pear'")
    from tqdm.auto import tqdm

    config = config or WorldConfig()
    env = FruitFieldEnv(target=target, config=config)
    success = wrong = timeout = 0
    lengths = []
    for i in tqdm(range(episodes), desc="evaluate", unit="episode", disable=not progress):
        rng = scenario_rng(seed, i)
        scenario = random_scenario(rng, config)
        policy.reset(int(rng.integers(2**31)))
        obs, info = env.reset(options={"scenario": scenario})
        while True:
            obs, r, term, trunc, info = env.step(policy.act(obs, info))
            if term:
                if info["fruit_kinds"][info["touched"]] == target:
                    success += 1
                    lengths.append(info["t"])
                else:
                    wrong += 1
                break
            if trunc:
                timeout += 1
                break
    n = float(episodes)
    return {"success_rate": success / n, "wrong_rate": wrong / n, "timeout_rate": timeout / n,
            "median_steps": float(np.median(lengths)) if lengths else float("nan"), "episodes": episodes}
