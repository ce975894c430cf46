"""Plain torch policy networks and their checkpoint files.

A trained policy is shipped as a small ``.pt`` file holding a dict (no pickled classes):

``format``        ``"ppl-publicself-policy"``
``version``       1
``role``          ``"meta"`` (reads belief features ``phi``) or ``"actor"`` (reads image strips)
``intention``     ``None`` for ``pi_meta`` (one network serves both), ``"apple"``/``"pear"`` for actors
``obs_dim``       input length (for actors: frames x image length)
``frame_stack``   frames an actor sees at once (1 for ``pi_meta``)
``hidden``        hidden layer widths (tanh activations)
``state_dict``    the weights
``training``      how it was trained (algorithm, steps, seed, wall time, command)

Loading needs torch only; stable-baselines3 is used for training, and by
:func:`policy_net_from_sb3` to convert a trained SB3 ``MlpPolicy`` (``publicself train`` and
``publicself import-policy`` both write their checkpoints through it).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import torch
from torch import nn

from ..errors import InputError

__all__ = ["PolicyNet", "save_checkpoint", "load_checkpoint", "policy_net_from_sb3", "CheckpointError", "N_ACTIONS"]

N_ACTIONS = 5
FORMAT = "ppl-publicself-policy"
VERSION = 1


class CheckpointError(InputError):
    """A policy checkpoint file that cannot be used."""


_BLOCK_ROWS = 8192  #: rows per block of :meth:`PolicyNet.log_probs` (its hidden layers then stay in the cache)


class PolicyNet(nn.Module):
    """An MLP from observations to the logits of the 5 actions (the layout of an SB3 ``MlpPolicy``'s
    actor head: ``policy_net`` then ``action_net``)."""

    def __init__(self, obs_dim: int, hidden=(64, 64), meta: dict[str, Any] | None = None):
        super().__init__()
        layers: list[nn.Module] = []
        d = obs_dim
        for w in hidden:
            layers += [nn.Linear(d, w), nn.Tanh()]
            d = w
        self.policy_net = nn.Sequential(*layers)
        self.action_net = nn.Linear(d, N_ACTIONS)
        self.obs_dim = obs_dim
        self.hidden = tuple(hidden)
        self.meta = dict(meta or {})

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits ``(..., 5)``."""
        return self.action_net(self.policy_net(x))

    def _logits(self, x: torch.Tensor) -> torch.Tensor:
        """:meth:`forward` without autograd, each tanh taken in place on its linear layer's fresh
        output (the same values, one allocation fewer per layer)."""
        h = x
        for layer in self.policy_net:
            h = h.tanh_() if type(layer) is nn.Tanh and h is not x else layer(h)
        return self.action_net(h)

    def log_probs(self, x: torch.Tensor, rationality: float = 1.0) -> torch.Tensor:
        """Log-probabilities of the 5 actions, with the logits scaled by ``rationality`` (which may
        be a tensor that requires grad: the network itself runs without autograd)."""
        if x.shape[-1] != self.obs_dim:
            raise InputError("features", tuple(x.shape), f"expected a last dimension of {self.obs_dim}")
        x = x.to(self.action_net.weight.dtype)
        with torch.no_grad():
            if math.prod(x.shape[:-1]) <= _BLOCK_ROWS:  # one block: the network as it is (no copies)
                z = self._logits(x)
            else:
                z = self._blocks(x.reshape(-1, x.shape[-1])).reshape(x.shape[:-1] + (N_ACTIONS,))
        z = z * rationality
        return z - torch.logsumexp(z, -1, keepdim=True)  # log_softmax, 3x faster on CPU for 5 actions

    def _blocks(self, rows: torch.Tensor) -> torch.Tensor:
        """:meth:`_logits` of ``rows`` (n, obs_dim) in blocks that fit in the cache (1.3 to 1.6x
        faster on 10^5 rows). The blocks are of equal size (at least half of ``_BLOCK_ROWS``), never
        a few rows: a row's values then come from the same kernel as in one pass over all rows, the
        same bits (a matrix of 1 to 3 rows takes another path in the BLAS; tests/policies check it)."""
        n = rows.shape[0]
        size = -(-n // -(-n // _BLOCK_ROWS))  # ceil(n / the number of blocks)
        z = torch.empty((n, N_ACTIONS), dtype=rows.dtype, device=rows.device)
        for i in range(0, n, size):
            z[i:i + size] = self._logits(rows[i:i + size])
        return z


def policy_net_from_sb3(policy, meta: dict[str, Any] | None = None, *, source: str | None = None) -> PolicyNet:
    """The :class:`PolicyNet` with the weights of a stable-baselines3 actor-critic ``MlpPolicy``'s
    action head (``mlp_extractor.policy_net`` then ``action_net``; the value head is dropped).

    Converts what ``PPO("MlpPolicy", env)`` and ``A2C("MlpPolicy", env)`` build on a 1-D
    observation: a flattening feature extractor, linear layers with tanh activations (SB3's default
    for these algorithms), a categorical distribution over the 5 actions. Anything else (another
    algorithm's policy, a CNN or custom feature extractor, another activation) is refused with a
    :class:`CheckpointError` naming it; such a model can still act through its ``.zip``
    (``--policy model.zip``)."""
    from stable_baselines3.common.distributions import CategoricalDistribution
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.common.torch_layers import FlattenExtractor

    use_zip = "; use the .zip itself with --policy model.zip"
    if not isinstance(policy, ActorCriticPolicy):
        raise CheckpointError("policy_class", type(policy).__name__, "only an actor-critic MlpPolicy (PPO, A2C) "
                              "converts to a PolicyNet" + use_zip, source=source)
    for name in ("features_extractor", "pi_features_extractor"):
        fx = getattr(policy, name, None)
        if fx is not None and type(fx) is not FlattenExtractor:
            raise CheckpointError(name, type(fx).__name__, "only MlpPolicy's FlattenExtractor converts to a PolicyNet "
                                  "(train with policy 'MlpPolicy' and no features_extractor_class)" + use_zip,
                                  source=source)
    if not isinstance(policy.action_dist, CategoricalDistribution) or policy.action_net.out_features != N_ACTIONS:
        raise CheckpointError("action_dist", type(policy.action_dist).__name__,
                              f"expected a categorical distribution over {N_ACTIONS} actions" + use_zip, source=source)
    layers = list(policy.mlp_extractor.policy_net)
    hidden: list[int] = []
    d = int(policy.features_dim)
    for i in range(0, len(layers), 2):
        lin, act = layers[i], layers[i + 1] if i + 1 < len(layers) else None
        if type(lin) is not nn.Linear or lin.in_features != d:
            raise CheckpointError(f"mlp_extractor.policy_net[{i}]", type(lin).__name__, "expected linear layers, each "
                                  "followed by an activation (net_arch=dict(pi=[64, 64]))" + use_zip, source=source)
        if type(act) is not nn.Tanh:
            raise CheckpointError("activation_fn", type(act).__name__ if act is not None else None,
                                  "PolicyNet has tanh layers; train with policy_kwargs=dict(activation_fn=torch.nn.Tanh) "
                                  "(the default of PPO and A2C)" + use_zip, source=source)
        hidden.append(lin.out_features)
        d = lin.out_features
    net = PolicyNet(int(policy.features_dim), tuple(hidden), meta)
    net.policy_net.load_state_dict(policy.mlp_extractor.policy_net.state_dict())
    net.action_net.load_state_dict(policy.action_net.state_dict())
    return net


def save_checkpoint(net: PolicyNet, path: str | os.PathLike) -> None:
    """Write ``net`` and its ``meta`` (role, intention, frame_stack, training) through
    :mod:`ppl_publicself.output` (atomic, regular files only: an earlier checkpoint stays intact
    until the new one is complete)."""
    from ..output import output_path

    blob = {"format": FORMAT, "version": VERSION, "obs_dim": net.obs_dim, "hidden": list(net.hidden),
            "state_dict": {k: v.detach().clone() for k, v in net.state_dict().items()}, **net.meta}
    with output_path(path) as tmp:
        torch.save(blob, tmp)


_WRITTEN_BY = "expected a .pt policy checkpoint written by `publicself train` or `publicself import-policy`"
_ROLE_USE = {"actor": "an actor policy on image strips: use it with --policy",
             "meta": "a pi_meta-style policy on belief features phi: use it with --likelihood or --policy"}
MAX_WIDTH = 1 << 16  # inputs or units of one layer; the shipped policies have 1024 inputs and 64 units
MAX_WEIGHTS = 50_000_000  # 200 MB of float32


def _why_unreadable(e: Exception) -> str:
    """What is wrong with a file ``torch.load`` refuses, in a few words (torch's own text runs to a paragraph)."""
    text = str(e).lower()
    if "central directory" in text or "zip archive" in text or isinstance(e, EOFError) or "eof" in text:
        return "truncated or damaged (not a complete torch zip archive)"
    if "weights only" in text or "weights_only" in text or "unpickl" in text or type(e).__name__ == "UnpicklingError":
        return "not a torch checkpoint of tensors and plain values (unreadable with weights_only=True)"
    return f"not a readable torch file ({type(e).__name__})"


def _read_blob(path: Path, src: str) -> dict:
    if not path.is_file():
        raise CheckpointError("checkpoint", src, "no such file; give the path of a .pt policy checkpoint", source=src)
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises many types for a corrupt file
        raise CheckpointError("checkpoint", path.name, f"{_why_unreadable(e)}; {_WRITTEN_BY}", source=src) from None
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        got = blob.get("format") if isinstance(blob, dict) else type(blob).__name__
        raise CheckpointError("format", got, f"not a {FORMAT!r} checkpoint; {_WRITTEN_BY}", source=src)
    if blob.get("version") != VERSION:
        raise CheckpointError("version", blob.get("version"), f"this version reads checkpoint version {VERSION}",
                              source=src)
    return blob


def _whole(v, lo: int, hi: int) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and lo <= v <= hi


def _check_header(blob: dict, src: str) -> None:
    """The fields a network is built from, checked before anything is allocated."""
    if not _whole(blob.get("obs_dim"), 1, MAX_WIDTH):
        raise CheckpointError("obs_dim", blob.get("obs_dim"), f"expected a whole number of inputs in [1, {MAX_WIDTH}] "
                              "(a damaged or hand-edited checkpoint?)", source=src)
    hidden = blob.get("hidden")
    if not isinstance(hidden, (list, tuple)) or len(hidden) > 16 or not all(_whole(w, 1, MAX_WIDTH) for w in hidden):
        raise CheckpointError("hidden", hidden, f"expected a list of at most 16 layer widths in [1, {MAX_WIDTH}] "
                              "(a damaged or hand-edited checkpoint?)", source=src)
    widths = [blob["obs_dim"], *hidden, N_ACTIONS]
    n_weights = sum(a * b for a, b in zip(widths, widths[1:]))
    if n_weights > MAX_WEIGHTS:
        raise CheckpointError("hidden", hidden, f"a network of {n_weights:,} weights with {blob['obs_dim']} inputs; "
                              f"at most {MAX_WEIGHTS:,} are read (the shipped ones have about 70,000)", source=src)
    if blob.get("role") not in _ROLE_USE:
        raise CheckpointError("role", blob.get("role"), "expected 'actor' or 'meta'", source=src)
    fs = blob.get("frame_stack", 1)
    if not _whole(fs, 1, blob["obs_dim"]) or blob["obs_dim"] % fs:
        raise CheckpointError("frame_stack", fs, f"expected a whole number >= 1 dividing obs_dim {blob['obs_dim']}",
                              source=src)
    if blob.get("intention") not in (None, "apple", "pear"):
        raise CheckpointError("intention", blob.get("intention"), "expected 'apple', 'pear' or null", source=src)
    if not isinstance(blob.get("state_dict"), dict):
        raise CheckpointError("state_dict", type(blob.get("state_dict")).__name__, "expected the network's weights "
                              "(a dict of tensors)", source=src)


def load_checkpoint(path: str | os.PathLike, *, role: str | None = None, obs_dim: int | None = None) -> PolicyNet:
    """Load a checkpoint written by :func:`save_checkpoint`; ``role``/``obs_dim`` are checked if given.
    Any failure is a one-line :class:`CheckpointError` naming the file and what is wrong."""
    path = Path(path)
    src = str(path)
    blob = _read_blob(path, src)
    _check_header(blob, src)
    if role is not None and blob["role"] != role:
        raise CheckpointError("role", blob["role"], f"{_ROLE_USE[blob['role']]}; here a {role!r} checkpoint is needed "
                              f"({_ROLE_USE[role].split(':')[0]})", source=src)
    if obs_dim is not None and blob["obs_dim"] != obs_dim:
        raise CheckpointError("obs_dim", blob["obs_dim"],
                              f"expected {obs_dim} inputs (the features of these world settings)", source=src)
    meta = {k: v for k, v in blob.items() if k not in ("format", "version", "obs_dim", "hidden", "state_dict")}
    net = PolicyNet(int(blob["obs_dim"]), tuple(blob["hidden"]), meta)
    try:
        net.load_state_dict(blob["state_dict"])
    except (RuntimeError, KeyError, TypeError, ValueError) as e:
        first = " ".join(str(e).split())[:160]
        raise CheckpointError("state_dict", "(weights)", f"weights do not fit the declared network ({first})",
                              source=src) from None
    bad = [k for k, v in net.state_dict().items() if v.is_floating_point() and not bool(torch.isfinite(v).all())]
    if bad:
        raise CheckpointError(f"state_dict.{bad[0]}", "(weights)", "holds NaN or infinite weights (a diverged "
                              "training run?); retrain, or use the shipped checkpoint", source=src)
    net.eval()
    for p in net.parameters():
        p.requires_grad_(False)
    return net
