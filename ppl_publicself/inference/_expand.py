"""The Pyro side of the engines: running a model's piece under enumeration (or partial
expansion), reading its sites' log-probabilities, and flattening the enumerated dims into
particles. See :mod:`ppl_publicself.inference.engines` for the algorithm."""

from __future__ import annotations

import pyro.distributions as dist
import torch
from pyro import poutine
from pyro.infer import config_enumerate
from pyro.poutine.messenger import Messenger

from ..errors import InputError
from ._hypotheses import _n_hyp
from ._resampling import _fc_values


class _PartialExpand(Messenger):
    """Expands each latent Categorical site of a particle plate into some of its values.

    A site with at most ``values`` values is expanded into all of them (as Pyro's enumeration
    would). A larger one is expanded, in every particle, into ``values`` of its values chosen
    by Fearnhead-Clifford resampling of its distribution ``q``: ``kappa`` solves
    ``sum_v min(1, q_v / kappa) = values``; the values with ``q_v >= kappa`` are kept exactly
    (the heaviest, e.g. "not noticed", always is when ``q_v >= 1 / values``), the others by
    systematic sampling (one uniform per particle, in the order of the values) with
    probability ``q_v / kappa``, and then weigh ``kappa``: an unbiased importance-sampled
    expansion with no value drawn twice. The values go to a new dim ``dim`` left of the plate;
    ``corrections[name]`` holds what to add to the site's log-probability for the importance
    weight (``log kappa - log q_v`` for a value kept by chance, 0 for one kept for sure, and
    ``-inf`` for a filler slot of a particle with fewer positive values than ``values``).
    """

    def __init__(self, values: int, dim: int, generator: torch.Generator):
        super().__init__()
        self.values, self.dim, self.gen = values, dim, generator
        self.corrections: dict[str, torch.Tensor] = {}

    def _pyro_sample(self, msg):
        fn = msg["fn"]
        if msg["is_observed"] or msg["value"] is not None or msg["infer"].get("enumerate") == "parallel" \
                or not isinstance(fn, dist.Categorical) or type(fn).__name__ == "_Subsample":
            return
        K = fn.probs.shape[-1]
        shape = (1,) * (-self.dim - 1 - len(fn.batch_shape))
        if K <= self.values:
            vals = torch.arange(K).reshape((K,) + shape + (1,) * len(fn.batch_shape))
            corr = torch.zeros(())
        else:
            vals, corr = _fc_values(fn.probs.double().reshape(-1, K), self.values, self.gen)
            vals = vals.reshape((self.values,) + shape + tuple(fn.batch_shape))
            corr = corr.reshape((self.values,) + shape + tuple(fn.batch_shape))
        self.corrections[msg["name"]] = corr
        msg["value"] = vals
        msg["done"] = True


def _trace(fn, first_dim: int, partial: "_PartialExpand | None" = None):
    try:
        if partial is None:
            return poutine.trace(poutine.enum(config_enumerate(fn, default="parallel"),
                                              first_available_dim=first_dim)).get_trace()
        partial.corrections = {}
        return poutine.trace(partial(fn)).get_trace()
    except InputError as e:
        # Pyro re-raises a model's error rebuilt from its message (with the trace's shapes appended):
        # the user gets the model's own error
        raise e.original() from None


def _site_logs(trace, corrections: dict | None = None, skip: str | None = None) -> torch.Tensor:
    total = torch.zeros((), dtype=torch.float64)
    for name, site in trace.nodes.items():
        if site["type"] != "sample" or name == skip or type(site["fn"]).__name__ == "_Subsample":
            continue
        total = total + site["fn"].log_prob(site["value"]).to(torch.float64)
        if corrections and name in corrections:
            total = total + corrections[name]
    return total


def _flatten(model, state: dict, total: torch.Tensor, n_parent: int):
    """Flatten enumeration dims into the particle dim.

    ``total`` has batch shape ``(*E, K or 1, N)`` (``K`` the model's enumerated hypotheses,
    the two intentions or intention x rationality); state tensors ``(*E', 1, N) + event``.
    Returns new state, log-weight increments ``(N', K)`` and parent indices ``(N',)``.
    """
    K = _n_hyp(model)
    nd = max([total.dim()] + [v.dim() - model.state_event_dims[k] for k, v in state.items() if k in model.state_event_dims])
    nd = max(nd, 2)
    batch = list(total.shape)
    batch = [1] * (nd - len(batch)) + batch
    for k, v in state.items():
        if k not in model.state_event_dims:
            continue
        e = model.state_event_dims[k]
        vb = list(v.shape[: v.dim() - e])
        vb = [1] * (nd - len(vb)) + vb
        batch = [max(a, b) for a, b in zip(batch, vb)]
    batch[-1] = max(batch[-1], n_parent)
    batch[-2] = K
    E = batch[:-2]
    N = batch[-1]
    tot = total.reshape([1] * (nd - total.dim()) + list(total.shape)).expand(E + [K, N])
    inc = tot.movedim(-2, -1).reshape(-1, K)
    new = {}
    for k, v in state.items():
        if k not in model.state_event_dims:
            new[k] = v
            continue
        e = model.state_event_dims[k]
        ev_shape = list(v.shape[v.dim() - e:])
        vb = list(v.shape[: v.dim() - e])
        v = v.reshape([1] * (nd - len(vb)) + vb + ev_shape)
        v = v.expand(E + [1, N] + ev_shape)
        new[k] = v.squeeze(-1 - e - 1).reshape([-1] + ev_shape) if e else v.squeeze(-2).reshape(-1)
    parent = torch.arange(N).expand(E + [N]).reshape(-1)
    return new, inc, parent
