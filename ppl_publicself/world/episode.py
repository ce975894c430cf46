"""Episodes: recorded rollouts, their JSON files, and exact replay.

An episode file records the scenario, the (effective) world settings, the target, the policy's
name, the seed, the actions, and for every step ``t = 0 .. len(actions)`` the actor's pose and
velocity and the visibility flags. Its JSON Schema ships with the package
(:func:`episode_schema`); :meth:`Episode.load` validates against it and, by default, replays
the actions and checks that the recorded poses match exactly.
"""

from __future__ import annotations

import copy
import json
import math
import os
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from ..errors import ConfigError, EpisodeError, ScenarioError
from .config import FRUIT_KINDS, WorldConfig
from .env import FruitFieldEnv
from .scenario import Scenario, read_json_file

__all__ = ["Episode", "rollout", "replay", "episode_schema", "FORMAT", "VERSION"]

FORMAT = "ppl-publicself-episode"
VERSION = 1
_POSE_FIELDS = ("x", "y", "heading", "vx", "vy")
_FLAG_FIELDS = ("actor_sees", "memory", "observer_sees_fruit", "attributed_sees")


@lru_cache(maxsize=1)
def episode_schema() -> dict[str, Any]:
    """The JSON Schema of episode files (shipped as ``schemas/episode.schema.json``)."""
    text = resources.files("ppl_publicself").joinpath("schemas/episode.schema.json").read_text()
    return json.loads(text)


def _path_str(path: Iterable) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out or "episode"


@dataclass
class Episode:
    """One recorded episode. ``steps[t]`` describes the state after ``t`` actions."""

    scenario: Scenario
    config: WorldConfig
    target: str
    policy: str
    seed: int | None
    actions: list[int]
    steps: list[dict[str, Any]]
    outcome: dict[str, Any]
    meta: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.actions)

    def prefix(self, n_actions: int) -> "Episode":
        """The episode as it stands after its first ``n_actions`` actions: those actions and the
        steps ``0 .. n_actions`` (what a subject can know at step ``n_actions - 1``, the pose the
        last action led to included). The outcome records no touch unless that touch is in it."""
        if isinstance(n_actions, bool) or not isinstance(n_actions, (int, np.integer)) or not 1 <= n_actions <= len(self.actions):
            raise EpisodeError("n_actions", n_actions, f"a whole number in 1..{len(self.actions)} (the episode's length)")
        n = int(n_actions)
        whole = n == len(self.actions)
        outcome = dict(self.outcome) if whole else {
            "touched": None, "touched_kind": None, "terminated": False, "truncated": False,
            "return": None, "length": n}
        return Episode(self.scenario, self.config, self.target, self.policy, self.seed, list(self.actions[:n]),
                       copy.deepcopy(self.steps[:n + 1]), outcome, dict(self.meta))

    # ------------------------------------------------------------------ arrays
    @property
    def poses(self) -> np.ndarray:
        """``(T + 1, 3)`` array of ``(x, y, heading)``."""
        return np.array([[s["x"], s["y"], s["heading"]] for s in self.steps], dtype=float)

    @property
    def velocities(self) -> np.ndarray:
        """``(T + 1, 2)`` array of ``(vx, vy)``."""
        return np.array([[s["vx"], s["vy"]] for s in self.steps], dtype=float)

    def flags(self, name: str) -> np.ndarray:
        """``(T + 1, F)`` boolean array of a per-fruit flag (``actor_sees``, ``memory``,
        ``observer_sees_fruit``, ``attributed_sees``), or ``(T + 1,)`` for ``observer_sees_actor``."""
        return np.array([s[name] for s in self.steps], dtype=bool)

    # ------------------------------------------------------------------ (de)serialisation
    def to_dict(self) -> dict[str, Any]:
        d = dict(self.meta)
        d.update({
            "format": FORMAT,
            "version": VERSION,
            "scenario": self.scenario.to_dict(),
            "world": self.config.to_dict(),
            "target": self.target,
            "policy": self.policy,
            "seed": self.seed,
            "actions": [int(a) for a in self.actions],
            "steps": copy.deepcopy(self.steps),
            "outcome": dict(self.outcome),
        })
        return d

    def save(self, path: str | os.PathLike) -> None:
        """Write the episode as JSON (atomically: a crash leaves no half-written file)."""
        from ..output import write_json

        write_json(path, self.to_dict())

    @classmethod
    def from_dict(cls, d: Any, *, verify: bool = True, source: str | None = None,
                  config: WorldConfig | None = None) -> "Episode":
        """Validate ``d`` against the schema and the world, and (``verify``) replay it.

        ``config``, when given, is the world the caller expects; an episode recorded under
        other settings is refused with the first setting that differs.
        """
        import jsonschema

        def err(fieldname, value, hint):
            return EpisodeError(fieldname, value, hint, source=source)

        if not isinstance(d, dict):
            raise err("episode", type(d).__name__, "expected a JSON object (an episode file)")
        validator = jsonschema.Draft202012Validator(episode_schema())
        errors = sorted(validator.iter_errors(d), key=lambda e: (len(e.absolute_path), list(map(str, e.absolute_path))))
        if errors:
            e = errors[0]
            hint = e.schema.get("description") if isinstance(e.schema, dict) else None
            if e.validator == "required":
                missing = [k for k in e.validator_value if k not in e.instance]
                raise err(_path_str(list(e.absolute_path) + [missing[0]]), None, "missing; episode files need this field")
            raise err(_path_str(e.absolute_path), e.instance, f"{hint}" if hint else e.message)
        try:
            world = WorldConfig.from_dict(d["world"])
        except ConfigError as e:
            f = e.field if e.field.startswith("world") else f"world.{e.field}"
            raise err(f, e.value, e.hint) from None
        if config is not None and config != world:
            cd, wd = config.to_dict(), world.to_dict()
            k = next(k for k in cd if cd[k] != wd[k])
            raise err(f"world.{k}", wd[k], f"this episode was recorded with other world settings (expected {cd[k]!r}); "
                      "re-record it under the expected world, or load it with that world")
        try:
            scenario = Scenario.from_dict(d["scenario"], world)
        except ScenarioError as e:
            raise err(f"scenario.{e.field}", e.value, e.hint) from None
        if scenario.world_config(world) != world:
            raise err("scenario.observer_area", d["scenario"].get("observer_area"),
                      "differs from world.observer_area; an episode's world is the effective one")
        actions, steps = list(d["actions"]), list(d["steps"])
        if len(steps) != len(actions) + 1:
            raise err("steps", f"{len(steps)} records", f"need one per step t = 0..{len(actions)}, i.e. {len(actions) + 1}")
        n = world.n_fruits
        for i, s in enumerate(steps):
            if s["t"] != i:
                raise err(f"steps[{i}].t", s["t"], f"steps must be in order; expected {i}")
            for k in _FLAG_FIELDS:
                if len(s[k]) != n:
                    raise err(f"steps[{i}].{k}", s[k], f"need one boolean per fruit ({n})")
            for k in _POSE_FIELDS:
                if not math.isfinite(s[k]):
                    raise err(f"steps[{i}].{k}", s[k], "must be a finite number")
        meta = {k: v for k, v in d.items() if k not in {"format", "version", "scenario", "world", "target", "policy",
                                                         "seed", "actions", "steps", "outcome"}}
        ep = cls(scenario, world, d["target"], d["policy"], d["seed"], [int(a) for a in actions], steps,
                 dict(d["outcome"]), meta)
        if verify:
            ep.verify(source=source)
        return ep

    @classmethod
    def load(cls, path: str | os.PathLike, *, verify: bool = True, config: WorldConfig | None = None) -> "Episode":
        """Read, validate and (by default) verify an episode file by replaying its actions."""
        path = Path(path)
        d = read_json_file(path, EpisodeError, "episode")
        return cls.from_dict(d, verify=verify, source=str(path), config=config)

    def verify(self, *, source: str | None = None) -> None:
        """Replay the actions from the scenario and check every recorded step exactly."""
        again = replay(self.scenario, self.actions, self.config, target=self.target, check_actions=True, source=source)
        for i, (mine, theirs) in enumerate(zip(self.steps, again.steps)):
            for k in _POSE_FIELDS + _FLAG_FIELDS + ("observer_sees_actor",):
                if mine[k] != theirs[k]:
                    raise EpisodeError(
                        f"steps[{i}].{k}", mine[k],
                        f"does not match the replay of the actions ({theirs[k]!r}): the poses do not follow from the "
                        "actions in this scenario and world; re-record with `publicself simulate --scenario FILE "
                        "--actions EPISODE.json --out NEW.json`", source=source)
        for k in ("touched", "touched_kind", "terminated", "truncated", "length"):
            if self.outcome.get(k) != again.outcome[k]:
                raise EpisodeError(f"outcome.{k}", self.outcome.get(k),
                                   f"does not match the replay ({again.outcome[k]!r})", source=source)
        ret = self.outcome.get("return")
        if ret is not None and not math.isclose(float(ret), again.outcome["return"], rel_tol=1e-9, abs_tol=1e-9):
            raise EpisodeError("outcome.return", ret,
                               f"does not match the replay ({again.outcome['return']!r} for target "
                               f"{self.target!r}); fix the target or the return", source=source)


def _record(env: FruitFieldEnv, info: dict[str, Any]) -> dict[str, Any]:
    x, y, h = (float(v) for v in info["pose"])
    vx, vy = (float(v) for v in info["velocity"])
    return {
        "t": int(info["t"]), "x": x, "y": y, "heading": h, "vx": vx, "vy": vy,
        "actor_sees": [bool(b) for b in info["actor_sees"]],
        "memory": [bool(b) for b in info["memory"]],
        "observer_sees_actor": bool(info["observer_sees_actor"]),
        "observer_sees_fruit": [bool(b) for b in info["observer_sees_fruit"]],
        "attributed_sees": [bool(b) for b in info["attributed_sees"]],
    }


def _run(env: FruitFieldEnv, scenario: Scenario, choose, policy_name: str, seed: int | None,
         n_actions: int | None = None, progress: bool = False) -> Episode:
    obs, info = env.reset(seed=seed, options={"scenario": scenario})
    steps = [_record(env, info)]
    actions: list[int] = []
    total = 0.0
    terminated = truncated = False
    limit = env.sim.config.max_steps if n_actions is None else n_actions
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=limit, desc="simulate", unit="step", leave=False, disable=None)  # none without a terminal
    while not (terminated or truncated) and len(actions) < limit:
        a = choose(len(actions), obs, info)
        obs, r, terminated, truncated, info = env.step(a)
        actions.append(int(a))
        steps.append(_record(env, info))
        total += r
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    touched = env.sim.touched
    outcome = {
        "touched": touched,
        "touched_kind": None if touched is None else FRUIT_KINDS[env.sim.fruit_kinds[touched]],
        "terminated": bool(terminated),
        "truncated": bool(truncated),
        "return": float(total),
        "length": len(actions),
    }
    return Episode(scenario, env.sim.config, env.target, policy_name, seed, actions, steps, outcome)


def rollout(policy, scenario: Scenario, config: WorldConfig | None = None, *, target: str = "apple",
            seed: int | None = None, max_steps: int | None = None, progress: bool = False) -> Episode:
    """Run ``policy`` (``reset(seed)`` / ``act(obs, info)``) in ``scenario`` until a fruit is
    touched or the step limit; ``seed`` seeds the policy and is recorded. A policy with a
    ``start(scenario, config, target)`` method is told where it acts before the first step."""
    env = FruitFieldEnv(target=target, config=config, max_steps=max_steps)
    policy.reset(seed)
    start = getattr(policy, "start", None)
    if callable(start):  # a policy that looks ahead in the world (e.g. the legible actor) learns where it acts
        start(scenario, env.config, target)
    return _run(env, scenario, lambda i, obs, info: policy.act(obs, info), getattr(policy, "name", type(policy).__name__),
                seed, progress=progress)


def replay(scenario: Scenario, actions: Sequence[int], config: WorldConfig | None = None, *,
           target: str = "apple", policy: str = "replay", seed: int | None = None,
           check_actions: bool = True, source: str | None = None) -> Episode:
    """Apply recorded ``actions`` in ``scenario`` (possibly edited: a counterfactual).

    The replay stops early if a fruit is touched or the step limit is reached before the actions
    run out (in an edited scenario the actor may reach a fruit sooner); the returned episode then
    has fewer actions.
    With ``check_actions`` an action outside 0..4 is refused with its index.
    """
    acts = list(actions)
    if check_actions:
        for i, a in enumerate(acts):
            if not isinstance(a, (int, np.integer)) or isinstance(a, bool) or not 0 <= int(a) <= 4:
                raise EpisodeError(f"actions[{i}]", a, "actions are integers 0..4 (forward, backward, turn_cw, turn_ccw, noop)",
                                   source=source)
    cfg = scenario.world_config(config)
    env = FruitFieldEnv(target=target, config=cfg)
    return _run(env, scenario, lambda i, obs, info: acts[i], policy, seed, n_actions=len(acts))
