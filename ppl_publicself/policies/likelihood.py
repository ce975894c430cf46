"""Action likelihoods: belief features in, log-probabilities of the 5 actions out.

Everything downstream (the models, the CLI) takes an *action likelihood*: any callable

``likelihood(features: Tensor[..., D], rationality: float = 1.0) -> Tensor[..., 5]``

returning log-probabilities (rows that log-sum-exp to 0), where ``features`` are ``phi`` vectors
(:mod:`ppl_publicself.policies.features`) and ``rationality`` scales the logits (a Boltzmann
inverse temperature: 0 is uniform, large is greedy). Two are provided:

* :class:`MetaLikelihood`, the trained ``pi_meta`` network (the paper's choice);
* :class:`HeuristicLikelihood`, a training-free Boltzmann policy over hand-made action values.

A user-written function with the same signature can be passed wherever a likelihood is expected.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path
from typing import Callable, Protocol, runtime_checkable

import torch

from .._plugins import installed
from .._checks import real
from ..errors import InputError
from .features import N_SELF, SLOT_FEATURES, feature_dim
from .networks import load_checkpoint

__all__ = ["ActionLikelihood", "MetaLikelihood", "HeuristicLikelihood", "get_likelihood", "check_likelihood",
           "shipped_checkpoint"]

_NS = len(SLOT_FEATURES)


@runtime_checkable
class ActionLikelihood(Protocol):
    """``(features (..., D), rationality) -> log-probabilities (..., 5)``."""

    def __call__(self, features: torch.Tensor, rationality: float = 1.0) -> torch.Tensor: ...


def shipped_checkpoint(name: str) -> Path:
    """Path of a checkpoint shipped in the package (``pi_meta``, ``pi_a``, ``pi_p``)."""
    p = Path(str(resources.files("ppl_publicself.policies") / f"{name}.pt"))
    if not p.is_file():
        raise InputError("policy", name, f"no shipped checkpoint {p.name}; train one with `publicself train`")
    return p


class MetaLikelihood:
    """The trained ``pi_meta``: a plain torch MLP over ``phi`` features."""

    name = "pi_meta"

    def __init__(self, path: str | os.PathLike | None = None):
        self.path = Path(path) if path is not None else shipped_checkpoint("pi_meta")
        self.net = load_checkpoint(self.path, role="meta", obs_dim=feature_dim())
        self.training = self.net.meta.get("training", {})

    def __call__(self, features: torch.Tensor, rationality: float = 1.0) -> torch.Tensor:
        features = torch.as_tensor(features)
        out_dtype = features.dtype if features.is_floating_point() else torch.float32
        return self.net.log_probs(features.to(torch.float32), rationality).to(out_dtype)

    def __repr__(self) -> str:
        # the shipped checkpoint by its name, not by where this machine installed it: results
        # files and notebooks then read the same on every machine
        if self.path.resolve() == shipped_checkpoint("pi_meta").resolve():
            return "MetaLikelihood()"
        return f"MetaLikelihood({str(self.path)!r})"


class HeuristicLikelihood:
    """A training-free Boltzmann policy: ``softmax(beta * rationality * Q(phi))``.

    Action values: with a known target, move forward in proportion to how squarely the nearest
    known target lies ahead and turn toward it in proportion to its bearing; with none known,
    search by turning (counterclockwise preferred) and moving ahead a little. Backing up and
    doing nothing are always poor. ``beta`` is the rationality at ``rationality=1``.
    """

    name = "heuristic"

    def __init__(self, beta: float = 4.0):
        self.beta = real("beta", beta, "a finite rationality >= 0", lo=0.0)

    def values(self, features: torch.Tensor) -> torch.Tensor:
        """The hand-made action values ``Q`` ``(..., 5)``."""
        f = torch.as_tensor(features)
        f = f if f.is_floating_point() else f.float()
        known = f[..., N_SELF]
        cb, sb = f[..., N_SELF + 4], f[..., N_SELF + 5]
        turn_cw = -sb + 0.3 * (cb < 0.7).to(f.dtype) * (sb <= 0).to(f.dtype)
        turn_ccw = sb + 0.3 * (cb < 0.7).to(f.dtype) * (sb > 0).to(f.dtype)
        seek = torch.stack([cb, torch.full_like(cb, -1.0), turn_cw, turn_ccw, torch.full_like(cb, -0.5)], -1)
        search = torch.tensor([0.4, -1.0, 0.5, 0.8, -0.5], dtype=f.dtype, device=f.device).expand(seek.shape)
        return torch.where(known[..., None] > 0, seek, search)

    def __call__(self, features: torch.Tensor, rationality: float = 1.0) -> torch.Tensor:
        z = self.values(features) * (self.beta * rationality)
        return z - torch.logsumexp(z, -1, keepdim=True)

    def __repr__(self) -> str:
        return f"HeuristicLikelihood(beta={self.beta})"


def check_likelihood(fn: Callable, dim: int | None = None) -> Callable:
    """Check that ``fn`` behaves as an action likelihood on a small batch; return it."""
    if not callable(fn):
        raise InputError("likelihood", fn, "a callable (features, rationality) -> log-probabilities (..., 5)")
    dim = dim or feature_dim()
    x = torch.zeros(3, dim)
    x[:, 2] = 1.0
    try:
        out = fn(x, 1.0)
    except Exception as e:
        import traceback

        last = traceback.extract_tb(e.__traceback__)[-1]  # where it failed: the user's file and line
        raise InputError("likelihood", fn, f"calling it on a (3, {dim}) batch failed at {last.filename}, line "
                         f"{last.lineno}: {type(e).__name__}: {e}") from None
    if not isinstance(out, torch.Tensor) or tuple(out.shape) != (3, 5):
        got = tuple(out.shape) if isinstance(out, torch.Tensor) else type(out).__name__
        raise InputError("likelihood", got, "must return a tensor of log-probabilities of shape (batch, 5)")
    total = torch.logsumexp(out.double(), -1)
    if not torch.allclose(total, torch.zeros_like(total), atol=1e-4):
        raise InputError("likelihood", [round(float(v), 4) for v in total],
                         "rows must be log-probabilities (logsumexp 0); apply torch.log_softmax to logits")
    return fn


LIKELIHOOD_ENTRY_POINTS = "ppl_publicself.likelihoods"
_LIKELIHOODS: dict[str, Callable] = {}


def register_likelihood(name: str, factory: Callable[..., Callable]) -> None:
    """Make ``factory(**kwargs)`` (returning an action likelihood) available under ``name`` to
    :func:`get_likelihood`, :func:`ppl_publicself.models.make` and ``--likelihood`` of the CLI
    (also through a Python entry point in the group ``ppl_publicself.likelihoods``)."""
    if not isinstance(name, str) or not name.isidentifier() or name in ("pi_meta", "heuristic"):
        raise InputError("name", name, "an identifier other than the built-in 'pi_meta' and 'heuristic'")
    if not callable(factory):
        raise InputError("factory", factory, "a callable returning an action likelihood")
    _LIKELIHOODS[name] = factory


def likelihood_names() -> list[str]:
    """The built-in likelihoods, then those registered or installed as entry points."""
    return ["pi_meta", "heuristic"] + sorted((set(_LIKELIHOODS) | set(installed(LIKELIHOOD_ENTRY_POINTS))) - {"pi_meta", "heuristic"})


def get_likelihood(spec="pi_meta", **kwargs) -> Callable:
    """``"pi_meta"``, ``"heuristic"``, a registered name, a checkpoint path, or a callable
    (checked and returned)."""
    if callable(spec):
        return check_likelihood(spec)
    if spec == "pi_meta":
        return MetaLikelihood(**kwargs)
    if spec == "heuristic":
        return HeuristicLikelihood(**kwargs)
    if isinstance(spec, (str, os.PathLike)) and Path(spec).suffix == ".pt":
        return MetaLikelihood(spec)
    if isinstance(spec, str):
        if spec not in _LIKELIHOODS and spec in (eps := installed(LIKELIHOOD_ENTRY_POINTS)):
            register_likelihood(spec, eps[spec].load())
        if spec in _LIKELIHOODS:
            return check_likelihood(_LIKELIHOODS[spec](**kwargs))
    raise InputError("likelihood", spec, f"use one of {', '.join(likelihood_names())}, a pi_meta checkpoint path, "
                     "or a callable (features, rationality) -> log-probabilities")
