"""Training the shipped policies with stable-baselines3 PPO.

``pi_meta`` learns on belief features ``phi`` of the actor's own memory (the fruits it has seen so
far); ``pi_a`` and ``pi_p`` learn on the first-person image strip with the last
``frame_stack`` frames stacked. Both use the paper's rewards plus a potential-based shaping term
``gamma * P(s') - P(s)`` (Ng et al., 1999) where ``P`` is minus the distance to the nearest
*remembered* target (a fixed penalty while none is remembered). Shaping of this form leaves the
best policy unchanged and only speeds learning; evaluation uses the paper's rewards alone.

Full training is a documented command (see the README)::

    publicself train meta --steps 1500000 --seed 0 --out ppl_publicself/policies/pi_meta.pt
    publicself train actor --intention apple --steps 3000000 --seed 1 --out ppl_publicself/policies/pi_a.pt
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from ..errors import InputError
from ..world.config import FRUIT_KINDS, WorldConfig
from ..world.env import FruitFieldEnv
from .features import feature_dim, phi
from .networks import policy_net_from_sb3, save_checkpoint

__all__ = ["MetaFeatureWrapper", "ShapingWrapper", "train", "meta_features_from_info"]

PPO_DEFAULTS = dict(n_steps=256, batch_size=512, n_epochs=4, gamma=0.99, gae_lambda=0.95,
                    ent_coef=0.01, learning_rate=3e-4, clip_range=0.2)


def meta_features_from_info(info: dict[str, Any], intention: int, config: WorldConfig) -> np.ndarray:
    """``phi`` of the actor's own memory, from an environment ``info`` dict."""
    kinds = np.array([FRUIT_KINDS.index(k) for k in info["fruit_kinds"]])
    return phi(info["pose"], info["velocity"], (info["fruit_xy"], kinds, info["memory"]), intention,
               field=(config.cols, config.rows), speed=config.speed,
               view_range=config.view_range).astype(np.float32)


class MetaFeatureWrapper(gym.ObservationWrapper):
    """Replaces the image observation by ``phi`` of the actor's memory, for the env's target."""

    def __init__(self, env: FruitFieldEnv):
        super().__init__(env)
        self.intention = FRUIT_KINDS.index(env.unwrapped.target)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (feature_dim(),), np.float32)
        self._last_info: dict[str, Any] | None = None

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return self._features(info), info

    def step(self, action):
        obs, r, term, trunc, info = self.env.step(action)
        return self._features(info), r, term, trunc, info

    def observation(self, observation):  # pragma: no cover - reset/step are overridden
        return observation

    def _features(self, info):
        return meta_features_from_info(info, self.intention, self.env.unwrapped.sim.config)


class ShapingWrapper(gym.Wrapper):
    """Adds ``coef * (gamma * P(s') - P(s))``, ``P`` = -(distance to the nearest remembered target)
    / view range, or ``-none_penalty`` while no target is remembered; ``P`` = 0 at episode end."""

    def __init__(self, env, gamma: float = 0.99, coef: float = 0.1, none_penalty: float = 2.0):
        super().__init__(env)
        self.gamma, self.coef, self.none_penalty = gamma, coef, none_penalty
        self._p = 0.0

    def _potential(self, info) -> float:
        base = self.env.unwrapped
        target = FRUIT_KINDS.index(base.target)
        kinds = np.array([FRUIT_KINDS.index(k) for k in info["fruit_kinds"]])
        mask = info["memory"] & (kinds == target)
        if not mask.any():
            return -self.none_penalty
        d = np.hypot(*(info["fruit_xy"][mask] - info["pose"][:2]).T)
        return -float(d.min()) / base.sim.config.view_range

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._p = self._potential(info)
        return obs, info

    def step(self, action):
        obs, r, term, trunc, info = self.env.step(action)
        p = 0.0 if term else self._potential(info)
        shaped = r + self.coef * (self.gamma * p - self._p)
        self._p = p
        info["paper_reward"] = r
        return obs, shaped, term, trunc, info


class _OutcomeMonitor(gym.Wrapper):
    """Records, per finished episode, the paper return, length and whether the target was touched."""

    def __init__(self, env):
        super().__init__(env)
        self._ret, self._len = 0.0, 0

    def reset(self, **kwargs):
        self._ret, self._len = 0.0, 0
        return self.env.reset(**kwargs)

    def step(self, action):
        obs, r, term, trunc, info = self.env.step(action)
        self._ret += info.get("paper_reward", r)
        self._len += 1
        if term or trunc:
            base = self.env.unwrapped
            touched = info["touched"]
            success = touched is not None and info["fruit_kinds"][touched] == base.target
            info["outcome"] = {"return": self._ret, "length": self._len, "success": bool(success),
                               "wrong": bool(touched is not None and not success)}
        return obs, r, term, trunc, info


def _make_env(role: str, target: str, config: WorldConfig, shaping: float, gamma: float):
    def thunk():
        env = FruitFieldEnv(target=target, config=config)
        env = _OutcomeMonitor(ShapingWrapper(env, gamma=gamma, coef=shaping))
        if role == "meta":
            env = MetaFeatureWrapper(env)
        return env

    return thunk


#: most parallel environments of one training run (each is a Python environment in this process)
MAX_ENVS = 1024


def train(role: str, *, intention: str = "apple", steps: int = 1_000_000, seed: int = 0,
          out: str | os.PathLike, n_envs: int = 8, frame_stack: int = 4, shaping: float = 0.5,
          hidden=(64, 64), config: WorldConfig | None = None, progress: bool = True,
          curve: str | os.PathLike | None = None, command: str | None = None, **ppo_kwargs) -> dict[str, Any]:
    """Train ``pi_meta`` (``role="meta"``) or an actor policy (``role="actor"``) with PPO.

    Writes the checkpoint to ``out`` and a learning-curve PNG next to it (or to ``curve``);
    returns a summary (steps, wall time, final success rate over the last 200 episodes).
    """
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecFrameStack

    from ..output import check_writable

    _check_train_args(role, intention, steps, n_envs)

    check_writable(out, "out")  # before the training, not after it
    curve = Path(curve) if curve is not None else Path(out).with_suffix(".curve.png")
    check_writable(curve, "curve")
    config = config or WorldConfig()
    params = {**PPO_DEFAULTS, **ppo_kwargs}
    if "batch_size" not in ppo_kwargs:  # a minibatch never larger than one rollout (few --envs)
        params["batch_size"] = min(params["batch_size"], params["n_steps"] * n_envs)
    target = "apple" if role == "meta" else intention  # pi_meta serves both intentions by construction
    venv = DummyVecEnv([_make_env(role, target, config, shaping, params["gamma"]) for _ in range(n_envs)])
    venv.seed(seed)
    stack = frame_stack if role == "actor" else 1
    if stack > 1:
        venv = VecFrameStack(venv, stack)
    torch.manual_seed(seed)
    model = PPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=0,
                policy_kwargs=dict(net_arch=dict(pi=list(hidden), vf=list(hidden)), activation_fn=torch.nn.Tanh),
                **params)

    history: list[tuple[int, float, float, float]] = []  # (step, return, success, length)
    callback = _progress_callback(steps, f"train {role}" + ("" if role == "meta" else f" ({intention})"), progress,
                                  history)
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, callback=callback)
    wall = time.perf_counter() - t0

    net = policy_net_from_sb3(model.policy)
    last = history[-200:]
    summary = {"algorithm": "PPO (stable-baselines3)", "steps": int(model.num_timesteps), "seed": seed,
               "n_envs": n_envs, "wall_time_s": round(wall, 1), "shaping": shaping,
               "ppo": {k: v for k, v in params.items()},
               "final_success_rate": float(np.mean([h[2] for h in last])) if last else float("nan"),
               "command": command}
    net.meta = {"role": role, "intention": None if role == "meta" else intention, "frame_stack": stack,
                "world": config.to_dict(), "training": summary}
    save_checkpoint(net, out)
    if history:
        _plot_curve(history, curve, title=f"{role}" + ("" if role == "meta" else f" ({intention})"))
    summary["checkpoint"] = str(out)
    summary["curve"] = str(curve)
    return summary


def _check_train_args(role: str, intention: str, steps, n_envs) -> None:
    if role not in ("meta", "actor"):
        raise InputError("role", role, "train 'meta' (pi_meta on belief features) or 'actor' (pi_a / pi_p on images)")
    if intention not in FRUIT_KINDS:
        raise InputError("--intention", intention, "use 'apple' or 'pear'")
    if not isinstance(steps, int) or steps < 1:
        raise InputError("--steps", steps, "a positive number of environment steps")
    if not isinstance(n_envs, int) or isinstance(n_envs, bool) or not 1 <= n_envs <= MAX_ENVS:
        raise InputError("n_envs", n_envs, f"a whole number of parallel environments from 1 to {MAX_ENVS}")


def _progress_callback(steps: int, desc: str, progress: bool, history: list):
    """A stable-baselines3 callback: a progress bar with the recent success rate, and every
    finished episode's (step, return, success, length) appended to ``history``."""
    from stable_baselines3.common.callbacks import BaseCallback

    class _Progress(BaseCallback):
        def _on_training_start(self):
            from tqdm.auto import tqdm

            self.bar = tqdm(total=steps, desc=desc, unit="step", disable=not progress, smoothing=0.05)
            self.recent: list[dict] = []

        def _on_step(self):
            for info in self.locals["infos"]:
                if "outcome" in info:
                    self.recent.append(info["outcome"])
                    history.append((self.num_timesteps, info["outcome"]["return"], float(info["outcome"]["success"]),
                                    info["outcome"]["length"]))
            self.bar.update(self.training_env.num_envs)
            if self.n_calls % 50 == 0 and self.recent:
                last = self.recent[-200:]
                self.bar.set_postfix(success=f"{np.mean([o['success'] for o in last]):.2f}",
                                     steps=f"{np.median([o['length'] for o in last]):.0f}")
            return True

        def _on_training_end(self):
            self.bar.close()

    return _Progress()


def _plot_curve(history, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..world.render import save_figure

    h = np.array(history, dtype=float)
    w = max(1, min(200, len(h) // 10))
    kern = np.ones(w) / w
    smooth = lambda v: np.convolve(v, kern, mode="valid")  # noqa: E731
    x = h[w - 1:, 0]
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.2))
    ax[0].plot(x, smooth(h[:, 2]), color="tab:green")
    ax[0].set(xlabel="environment steps", ylabel=f"success rate (last {w} episodes)", ylim=(0, 1), title=title)
    ax[1].plot(x, smooth(h[:, 3]), color="tab:blue")
    ax[1].set(xlabel="environment steps", ylabel="episode length", title="steps per episode")
    fig.tight_layout()
    save_figure(fig, path, dpi=100)
