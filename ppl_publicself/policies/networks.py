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

Loading needs torch only; stable-baselines3 is used for training alone.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch
from torch import nn

from ..errors import InputError

__all__ = ["PolicyNet", "save_checkpoint", "load_checkpoint", "CheckpointError", "N_ACTIONS"]

N_ACTIONS = 5
FORMAT = "ppl-publicself-policy"
VERSION = 1


class CheckpointError(InputError):
    """A policy checkpoint file that cannot be used."""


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

    def log_probs(self, x: torch.Tensor, rationality: float = 1.0) -> torch.Tensor:
        """Log-probabilities of the 5 actions, with the logits scaled by ``rationality`` (which may
        be a tensor that requires grad: the network itself runs without autograd)."""
        if x.shape[-1] != self.obs_dim:
            raise InputError("features", tuple(x.shape), f"expected a last dimension of {self.obs_dim}")
        x = x.to(self.action_net.weight.dtype)
        with torch.no_grad():
            z = self.forward(x)
        z = z * rationality
        return z - torch.logsumexp(z, -1, keepdim=True)  # log_softmax, 3x faster on CPU for 5 actions


def save_checkpoint(net: PolicyNet, path: str | os.PathLike) -> None:
    """Write ``net`` and its ``meta`` (role, intention, frame_stack, training) through
    :mod:`ppl_publicself.output` (atomic, regular files only: an earlier checkpoint stays intact
    until the new one is complete)."""
    from ..output import output_path

    blob = {"format": FORMAT, "version": VERSION, "obs_dim": net.obs_dim, "hidden": list(net.hidden),
            "state_dict": {k: v.detach().clone() for k, v in net.state_dict().items()}, **net.meta}
    with output_path(path) as tmp:
        torch.save(blob, tmp)


def load_checkpoint(path: str | os.PathLike, *, role: str | None = None, obs_dim: int | None = None) -> PolicyNet:
    """Load a checkpoint written by :func:`save_checkpoint`; ``role``/``obs_dim`` are checked if given."""
    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise CheckpointError("checkpoint", src, "no such file; give the path of a .pt policy checkpoint", source=src)
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises many types for a corrupt file
        raise CheckpointError("checkpoint", src, f"not a readable torch checkpoint ({type(e).__name__}: {e}); "
                              "expected a file written by `publicself train`", source=src) from None
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        got = blob.get("format") if isinstance(blob, dict) else type(blob).__name__
        raise CheckpointError("format", got, f"expected a {FORMAT!r} checkpoint written by `publicself train`", source=src)
    if blob.get("version") != VERSION:
        raise CheckpointError("version", blob.get("version"), f"this version reads checkpoint version {VERSION}", source=src)
    if role is not None and blob.get("role") != role:
        raise CheckpointError("role", blob.get("role"), f"expected a {role!r} policy here", source=src)
    if obs_dim is not None and blob.get("obs_dim") != obs_dim:
        raise CheckpointError("obs_dim", blob.get("obs_dim"),
                              f"expected {obs_dim} inputs (the features of these world settings)", source=src)
    meta = {k: v for k, v in blob.items() if k not in ("format", "version", "obs_dim", "hidden", "state_dict")}
    net = PolicyNet(int(blob["obs_dim"]), tuple(blob["hidden"]), meta)
    try:
        net.load_state_dict(blob["state_dict"])
    except (RuntimeError, KeyError) as e:
        raise CheckpointError("state_dict", "(weights)", f"weights do not fit the declared network: {e}", source=src) from None
    bad = [k for k, v in net.state_dict().items() if v.is_floating_point() and not bool(torch.isfinite(v).all())]
    if bad:
        raise CheckpointError(f"state_dict.{bad[0]}", "(weights)", "holds NaN or infinite weights (a diverged "
                              "training run?); retrain, or use the shipped checkpoint", source=src)
    net.eval()
    for p in net.parameters():
        p.requires_grad_(False)
    return net
