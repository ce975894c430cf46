"""Bring your own agent: stable-baselines3 models (``.zip``) trained on this package's environment.

* :func:`load_sb3_model` reads a model written by ``model.save("model.zip")`` (PPO, A2C, DQN or
  any other SB3 algorithm with the environment's ``Discrete(5)`` actions), on the CPU, and checks
  its spaces against the environment's;
* :class:`SB3Actor` drives rollouts with it (``publicself simulate --policy model.zip``);
* :func:`import_sb3_policy` converts a PPO/A2C ``MlpPolicy`` with tanh layers (their default) to
  this package's plain-torch checkpoint (``publicself import-policy model.zip --out policy.pt``).

A model fits the environment in one of two roles, told apart by its observation space:

``"actor"``
    trained on the first-person image strip of ``gymnasium.make("ppl_publicself/FruitField-v0")``,
    ``Box(0, 1, (4 * n_rays,), float32)``, or on ``k`` such strips stacked by ``VecFrameStack``,
    ``(4 * n_rays * k,)`` (as ``pi_a`` and ``pi_p`` are, with ``k = 4``);
``"meta"``
    trained on belief features ``phi`` of the actor's own memory through
    :class:`~ppl_publicself.policies.training.MetaFeatureWrapper`, ``Box(-inf, inf, (30,), float32)``
    (as ``pi_meta`` is).

**A .zip is trusted code.** stable-baselines3 stores parts of a model (its spaces, its policy
class, its schedules) with cloudpickle, and reading a ``.zip`` unpickles them: like any pickle,
a ``.zip`` can run arbitrary code when it is loaded. Load only models you trained or trust. (This
package's ``.pt`` checkpoints hold tensors and plain values only, read with ``weights_only=True``.)

Not in a ``.zip`` and so not applied: ``VecNormalize`` statistics (train without observation
normalisation) and the target an actor was trained for (give it as ``target``/``--target``).
"""

from __future__ import annotations

import hashlib
import inspect
import json
import os
import warnings
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from gymnasium import spaces

from .._version import __version__
from ..errors import InputError
from ..world.config import FRUIT_KINDS, WorldConfig
from ..world.physics import N_CHANNELS
from .features import feature_dim
from .networks import N_ACTIONS, CheckpointError, PolicyNet, policy_net_from_sb3, save_checkpoint
from .sampling import FrameStack, sample_action
from .training import meta_features_from_info

__all__ = ["SB3Model", "SB3Actor", "load_sb3_model", "sb3_policy_net", "import_sb3_policy", "expected_spaces"]

ROLES = ("actor", "meta")
_SAVE_HINT = "expected a stable-baselines3 model written by model.save('model.zip')"
_ENV_HINT = "train on gymnasium.make('ppl_publicself/FruitField-v0') (see the README)"


def _no_schedule(_progress_remaining: float) -> float:
    return 0.0


#: saved training schedules are replaced on loading, not unpickled: acting does not use them, and
#: cloudpickled functions often fail across Python versions (the RL Zoo loads models the same way)
_CUSTOM_OBJECTS = {"learning_rate": 0.0, "lr_schedule": _no_schedule, "clip_range": _no_schedule,
                   "clip_range_vf": None, "exploration_schedule": _no_schedule}


def _show(space) -> str:
    """A space on one line (numpy breaks the bounds of long boxes over lines)."""
    return " ".join(repr(space).split())


def expected_spaces(config: WorldConfig | None = None) -> dict[str, spaces.Space]:
    """The observation space of each role in ``config``'s world (one frame for ``"actor"``) and the
    action space: ``{"actor": Box(0, 1, (4 * n_rays,)), "meta": Box(-inf, inf, (30,)), "action": Discrete(5)}``."""
    config = config or WorldConfig()
    return {"actor": spaces.Box(0.0, 1.0, (N_CHANNELS * config.n_rays,), np.float32),
            "meta": spaces.Box(-np.inf, np.inf, (feature_dim(),), np.float32),
            "action": spaces.Discrete(N_ACTIONS)}


def _role_of(obs_space, config: WorldConfig) -> tuple[str, int] | None:
    """``(role, frames)`` for an observation space the environment gives, else ``None``."""
    exp = expected_spaces(config)
    if obs_space == exp["meta"]:
        return "meta", 1
    frame = exp["actor"].shape[0]
    if (isinstance(obs_space, spaces.Box) and len(obs_space.shape) == 1 and obs_space.dtype == np.float32
            and obs_space.shape[0] >= frame and obs_space.shape[0] % frame == 0):
        k = obs_space.shape[0] // frame
        if obs_space == spaces.Box(0.0, 1.0, (frame * k,), np.float32):
            return "actor", k
    return None


def _space_mismatch(obs_space, config: WorldConfig, src: str, also: str = "") -> CheckpointError:
    exp = expected_spaces(config)
    n = exp["actor"].shape[0]
    return CheckpointError("observation_space", _show(obs_space),
                           f"not this package's environment; expected {_show(exp['actor'])} (the first-person image "
                           f"strip, or ({n} * k,) with k frames stacked by VecFrameStack) or {_show(exp['meta'])} "
                           f"(belief features phi, MetaFeatureWrapper){also}; {_ENV_HINT}", source=src)


@dataclass
class SB3Model:
    """A stable-baselines3 model read from a ``.zip`` and checked against the environment."""

    path: Path
    """The ``.zip`` it was read from."""
    algorithm: str
    """The SB3 algorithm class that loaded it, e.g. ``"PPO"``."""
    model: Any
    """The :class:`stable_baselines3.common.base_class.BaseAlgorithm`, on the CPU."""
    role: str
    """``"actor"`` (image strips) or ``"meta"`` (belief features ``phi``)."""
    frame_stack: int
    """Image strips the model sees at once (1 for ``"meta"``)."""
    obs_dim: int
    """Length of the model's observation vector."""
    saved: dict[str, Any] = field(default_factory=dict)
    """What the ``.zip`` records about its training: ``num_timesteps``, ``seed``, ``n_envs``,
    scalar hyperparameters, the SB3 version, and the file's ``sha256``."""

    @property
    def policy(self):
        """The model's torch policy (``model.policy``)."""
        return self.model.policy


def _read_archive(path: Path, src: str) -> tuple[str, str | None]:
    """The ``data`` entry (JSON text) and the SB3 version of a model archive; every entry's CRC is checked."""
    try:
        with zipfile.ZipFile(path) as zf:
            names = zf.namelist()
            if "data" not in names or "policy.pth" not in names:
                raise CheckpointError("model", src, f"a zip archive without the 'data' and 'policy.pth' entries of a "
                                      f"stable-baselines3 model (it holds {sorted(names)[:6]}): a truncated file, or not "
                                      f"a model; {_SAVE_HINT}", source=src)
            bad = zf.testzip()
            if bad is not None:
                raise zipfile.BadZipFile(f"entry {bad!r} is damaged (CRC mismatch)")
            text = zf.read("data").decode("utf-8")
            version = (zf.read("_stable_baselines3_version").decode("utf-8", "replace").strip()
                       if "_stable_baselines3_version" in names else None)
    except CheckpointError:
        raise
    except (zipfile.BadZipFile, zipfile.LargeZipFile, zlib.error, EOFError, UnicodeDecodeError, NotImplementedError,
            ValueError) as e:
        raise CheckpointError("model", src, f"not a readable zip archive ({type(e).__name__}: {e}); a truncated or "
                              f"damaged file? {_SAVE_HINT}", source=src) from None
    return text, version


def _read_data(text: str, src: str) -> tuple[dict, dict]:
    """The saved settings: as stored (JSON) and deserialised by SB3 (this unpickles the spaces and the policy class)."""
    from stable_baselines3.common.save_util import json_to_data

    try:
        raw = json.loads(text)
    except json.JSONDecodeError as e:
        raise CheckpointError("model", src, f"its 'data' entry is not JSON ({e}); {_SAVE_HINT}", source=src) from None
    if not isinstance(raw, dict):
        raise CheckpointError("model", src, f"its 'data' entry is not a JSON object; {_SAVE_HINT}", source=src)
    with warnings.catch_warnings(record=True) as caught:  # SB3 warns (and skips) what it cannot unpickle
        warnings.simplefilter("always")
        try:
            data = json_to_data(text, custom_objects={k: v for k, v in _CUSTOM_OBJECTS.items() if k in raw})
        except Exception as e:  # an unpickling failure can raise nearly anything
            raise CheckpointError("model", src, f"cannot read its saved settings ({type(e).__name__}: {e}); it may "
                                  "need a package (or Python version) it was saved with", source=src) from None
    for key in ("observation_space", "action_space", "policy_class"):
        if key not in data:
            why = "; ".join(str(w.message).splitlines()[0] for w in caught if key in str(w.message)) or "missing"
            raise CheckpointError(key, None, f"the model's saved {key} cannot be read ({why}); {_SAVE_HINT}",
                                  source=src)
    return raw, data


def _algorithm_classes() -> list[type]:
    """Every stable-baselines3 algorithm class imported (SB3's own, and sb3-contrib's where installed)."""
    import stable_baselines3  # noqa: F401  (imports its algorithms)
    from stable_baselines3.common.base_class import BaseAlgorithm

    try:
        import sb3_contrib  # noqa: F401  (optional; not a dependency of this package)
    except ImportError:
        pass
    out, todo = [], list(BaseAlgorithm.__subclasses__())
    while todo:
        cls = todo.pop()
        todo.extend(cls.__subclasses__())
        if getattr(cls, "policy_aliases", None) and not inspect.isabstract(cls):
            out.append(cls)
    return sorted(set(out), key=lambda c: c.__name__)


def _candidates(policy_class, raw: dict) -> list[type]:
    """Algorithms that build ``policy_class``, the best match of their constructor's parameters to
    the saved attributes first (the ``data`` entry does not name the algorithm: PPO and A2C both
    use ``ActorCriticPolicy``, but only PPO saves ``clip_range`` and ``n_epochs``)."""
    skip = {"self", "policy", "env", "device", "_init_setup_model", "kwargs"}

    def score(cls):
        params = set(inspect.signature(cls.__init__).parameters) - skip
        return len(params & set(raw)) - len(params - set(raw))

    fits = [cls for cls in _algorithm_classes()
            if isinstance(policy_class, type) and any(isinstance(v, type) and issubclass(policy_class, v)
                                                      for v in cls.policy_aliases.values())]
    return sorted(fits, key=score, reverse=True)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _check_finite(policy, src: str) -> None:
    """Refuse a model whose weights hold NaN or infinities (every action would be NaN)."""
    for name, t in policy.state_dict().items():
        if torch.is_tensor(t) and t.is_floating_point() and not bool(torch.isfinite(t).all()):
            raise CheckpointError(f"weights {name}", f"{int((~torch.isfinite(t)).sum())} of {t.numel()} values "
                                  "NaN or infinite", "a trained model has finite weights; retrain it, or save it "
                                  "again before training diverged", source=src)


def load_sb3_model(path: str | os.PathLike, *, config: WorldConfig | None = None, role: str | None = None) -> SB3Model:
    """Read a stable-baselines3 ``.zip`` on the CPU and check it against the environment of ``config``.

    The archive, its saved settings and its spaces are checked before the model is built: the
    action space must be ``Discrete(5)`` and the observation space one of the two roles' (see the
    module's description); ``role``, if given, must be the one the observation space says. Any
    failure is a one-line :class:`~ppl_publicself.policies.CheckpointError` naming the file, the
    field, what it holds and what was expected.

    The algorithm is the SB3 class (SB3's own, and sb3-contrib's where installed) that builds the
    saved policy class and whose parameters best match the saved ones; the model is loaded with
    its ``load(path, device="cpu")``. **Loading unpickles code: use trusted files only.**
    """
    config = config or WorldConfig()
    if role is not None and role not in ROLES:
        raise InputError("role", role, "use 'actor' (image strips) or 'meta' (belief features phi)")
    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise CheckpointError("model", src, f"no such file; {_SAVE_HINT}", source=src)
    text, version = _read_archive(path, src)
    raw, data = _read_data(text, src)
    obs, act = data["observation_space"], data["action_space"]
    act_ok = act == expected_spaces(config)["action"]
    found = _role_of(obs, config)
    if found is None:
        raise _space_mismatch(obs, config, src, also="" if act_ok else f"; its action_space {_show(act)} is not "
                              "Discrete(5) either")
    if not act_ok:
        raise CheckpointError("action_space", _show(act), f"not this package's environment; expected Discrete(5), its "
                              f"actions (forward, backward, turn_cw, turn_ccw, noop); {_ENV_HINT}", source=src)
    got_role, frames = found
    if role is not None and role != got_role:
        what = "belief features phi" if got_role == "meta" else "first-person image strips"
        raise CheckpointError("role", role, f"the model reads {_show(obs)} ({what}), so its role is {got_role!r}; "
                              f"give --role {got_role} or leave --role out", source=src)
    policy_class = data["policy_class"]
    pname = getattr(policy_class, "__name__", str(policy_class))
    if "recurrent" in pname.lower() or "lstm" in pname.lower():
        raise CheckpointError("policy_class", pname, "a recurrent policy keeps a state from step to step, which a "
                              "rollout here does not carry; use a feed-forward policy (MlpPolicy)", source=src)
    cands = _candidates(policy_class, raw)
    if not cands:
        raise CheckpointError("policy_class", pname, "no installed stable-baselines3 algorithm builds this policy "
                              "class; it may need sb3-contrib or the package that defines it", source=src)
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

    errors = []
    model = None
    for cls in cands:
        extra = {"buffer_size": 1} if issubclass(cls, OffPolicyAlgorithm) else {}  # no replay memory to act
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # SB3's notes on old formats; the checks here are the ones that count
                model = cls.load(path, device="cpu", custom_objects=dict(_CUSTOM_OBJECTS), **extra)
            break
        except Exception as e:  # SB3 raises assertions, KeyError, RuntimeError, ValueError ...
            errors.append(f"{cls.__name__}: {type(e).__name__}: {' '.join(str(e).split())[:200]}")
    if model is None:
        raise CheckpointError("model", src, f"stable-baselines3 could not load it ({'; '.join(errors)})", source=src)
    model.policy.set_training_mode(False)
    _check_finite(model.policy, src)
    keep = ("n_steps", "batch_size", "n_epochs", "gamma", "gae_lambda", "ent_coef", "vf_coef", "max_grad_norm",
            "buffer_size", "learning_starts", "tau", "target_update_interval")
    saved = {"num_timesteps": raw.get("num_timesteps"), "seed": raw.get("seed"), "n_envs": raw.get("n_envs"),
             "hyperparameters": {k: raw[k] for k in keep if isinstance(raw.get(k), (int, float))
                                 and not isinstance(raw.get(k), bool)},
             "stable_baselines3_version": version, "sha256": _sha256(path)}
    return SB3Model(path, type(model).__name__, model, got_role, frames, int(obs.shape[0]), saved)


class SB3Actor:
    """An actor policy driven by a stable-baselines3 model (see :func:`load_sb3_model`).

    Role ``"actor"``: sees the image strip, its last ``frame_stack`` strips stacked as
    ``VecFrameStack`` stacks them. Role ``"meta"``: sees ``phi`` of the actor's own memory for the
    ``target`` (as ``pi_meta`` does). Samples from the model's action distribution with its own
    seeded generator, so a rollout is fixed by its seed; a model without a distribution (DQN and
    other value-based ones) takes its greedy action. ``greedy`` takes the most probable action.
    """

    def __init__(self, path: str | os.PathLike, *, target: str = "apple", config: WorldConfig | None = None,
                 name: str | None = None, greedy: bool = False):
        if target not in FRUIT_KINDS:
            raise InputError("target", target, "use 'apple' or 'pear'")
        self.config = config or WorldConfig()
        self.sb3 = load_sb3_model(path, config=self.config)
        self.path = self.sb3.path
        self.role = self.sb3.role
        self.intention = target
        self.name = name or self.path.stem
        self.greedy = greedy
        self._frames = FrameStack(self.sb3.frame_stack, self.sb3.obs_dim, self.name)
        self.reset(None)

    @property
    def policy(self):
        """The model's torch policy."""
        return self.sb3.policy

    def reset(self, seed: int | None = None) -> None:
        self._rng = np.random.default_rng(seed)
        self._frames.reset()

    def observe(self, observation, info) -> np.ndarray:
        """The vector the model reads at this step (stacked strips, or ``phi``)."""
        if self.role == "meta":
            return meta_features_from_info(info, FRUIT_KINDS.index(self.intention), self.config)
        return self._frames.push(observation, info)

    @torch.no_grad()
    def log_probs(self, x) -> torch.Tensor | None:
        """Log-probabilities ``(..., 5)`` of the model's actions for observations ``x``, or ``None``
        for a model without an action distribution."""
        get = getattr(self.policy, "get_distribution", None)
        if get is None:
            return None
        obs, _ = self.policy.obs_to_tensor(np.asarray(x, dtype=np.float32))
        return get(obs).distribution.logits

    def action_log_probs(self, observation, info) -> torch.Tensor | None:
        """(5,) log-probabilities of the actions at this step, or ``None`` for a model without a
        distribution (the frame joins the stack: call once per step)."""
        logp = self.log_probs(self.observe(observation, info))
        return None if logp is None else logp.reshape(-1)

    def act(self, observation, info) -> int:
        x = self.observe(observation, info)
        logp = self.log_probs(x)
        if logp is None:
            action, _ = self.policy.predict(x, deterministic=True)
            return int(np.asarray(action).reshape(-1)[0])
        return sample_action(logp.reshape(-1), self._rng, self.greedy)


def sb3_policy_net(sb3: SB3Model, *, source: str | None = None) -> PolicyNet:
    """The :class:`~ppl_publicself.policies.PolicyNet` of a loaded model (see
    :func:`~ppl_publicself.policies.networks.policy_net_from_sb3`), checked to give its action
    probabilities (to 1e-6 on 512 seeded observations; the largest difference is in
    ``net.meta["conversion_max_abs_diff"]``)."""
    src = source or str(sb3.path)
    net = policy_net_from_sb3(sb3.policy, source=src)
    if net.obs_dim != sb3.obs_dim:
        raise CheckpointError("features_dim", net.obs_dim, f"expected {sb3.obs_dim}, the model's observation length",
                              source=src)
    g = torch.Generator().manual_seed(0)
    if sb3.role == "meta":
        x = torch.randn(512, sb3.obs_dim, generator=g)
    else:
        x = torch.rand(512, sb3.obs_dim, generator=g)
    with torch.no_grad():
        want = sb3.policy.get_distribution(x).distribution.probs.double()
        got = net.log_probs(x).exp().double()
    diff = float((want - got).abs().max())
    if not diff < 1e-6:
        raise CheckpointError("policy", type(sb3.policy).__name__, f"the converted network's action probabilities "
                              f"differ from the model's by up to {diff:.2g} (a customised policy class?); use the .zip "
                              "itself with --policy model.zip", source=src)
    net.meta["conversion_max_abs_diff"] = diff
    return net


def import_sb3_policy(path: str | os.PathLike, out: str | os.PathLike, *, role: str | None = None,
                      intention: str | None = None, config: WorldConfig | None = None,
                      command: str | None = None) -> dict[str, Any]:
    """Convert a stable-baselines3 PPO/A2C ``MlpPolicy`` (tanh layers) in ``path`` to a ``.pt``
    checkpoint at ``out`` (:func:`~ppl_publicself.policies.save_checkpoint`), the format of the
    shipped policies: ``--policy out`` then acts as the model does, and a ``"meta"`` checkpoint
    serves as ``--likelihood out``.

    ``role`` defaults to the one the model's observation space says; ``intention`` is the target an
    ``"actor"`` model was trained for (default apple; ``None`` for ``"meta"``, whose features serve
    both). The checkpoint records the world (``config``, default the paper's: a ``.zip`` does not
    record the world it was trained in, only its observation length, which is checked) and the
    provenance: the algorithm, steps, seed, hyperparameters and SB3 version the ``.zip`` holds, its
    file name and sha256, and ``command``. Returns a summary. **Loading unpickles code: use trusted
    files only.**
    """
    from ..output import check_writable

    check_writable(out, "out")
    config = config or WorldConfig()
    sb3 = load_sb3_model(path, config=config, role=role)
    if sb3.role == "meta" and intention is not None:
        raise InputError("--intention", intention, "a 'meta' policy reads belief features phi, which serve both "
                         "intentions (the intention picks which fruits come first); leave --intention out")
    if intention is not None and intention not in FRUIT_KINDS:
        raise InputError("--intention", intention, "use 'apple' or 'pear'")
    intention = None if sb3.role == "meta" else (intention or "apple")
    net = sb3_policy_net(sb3)
    training = {"algorithm": f"{sb3.algorithm} (stable-baselines3)", "steps": sb3.saved["num_timesteps"],
                "seed": sb3.saved["seed"], "n_envs": sb3.saved["n_envs"],
                "hyperparameters": sb3.saved["hyperparameters"],
                "stable_baselines3_version": sb3.saved["stable_baselines3_version"],
                "imported_from": sb3.path.name, "sha256": sb3.saved["sha256"],
                "imported_by": f"ppl-publicself {__version__}",
                "conversion_max_abs_diff": net.meta.pop("conversion_max_abs_diff"),
                "world_note": "assumed: the .zip records no world settings, only its observation length (checked)",
                "command": command}
    net.meta = {"role": sb3.role, "intention": intention, "frame_stack": sb3.frame_stack, "world": config.to_dict(),
                "training": training}
    save_checkpoint(net, out)
    return {"checkpoint": str(out), "role": sb3.role, "intention": intention, "frame_stack": sb3.frame_stack,
            "obs_dim": sb3.obs_dim, "hidden": list(net.hidden), "algorithm": sb3.algorithm,
            "steps": training["steps"], "seed": training["seed"],
            "max_abs_diff": training["conversion_max_abs_diff"]}
