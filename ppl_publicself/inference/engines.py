"""Inference engines: exact enumeration and sequential importance sampling (SIS).

Both run the same model object (``init(state, num_particles)`` / ``step(state, t)``) under
Pyro's enumeration handler, so the intention site is always enumerated by Pyro (at dim -2)
and each particle carries an exact log-belief over the two intentions (Rao-Blackwellisation).
They differ only in the other latents:

* :class:`Enumeration` also enumerates every other discrete site (``config_enumerate``) and
  merges equal states after each step: an exact forward algorithm over (layout, attributed
  belief). Feasible when the state space is small (small worlds, or deterministic beliefs).
* :class:`SIS` samples them from the prior (a bootstrap proposal) in ``particles`` particles,
  weights by the observed actions, and resamples systematically when the effective sample size
  falls below ``ess_threshold * particles``.

Pyro's own ``SMCFilter`` is not used: it does not support enumeration, and under
``poutine.enum`` it gives silently wrong weights.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pyro
import pyro.distributions as dist
import torch
from pyro import poutine
from pyro.infer import config_enumerate
from pyro.poutine.messenger import Messenger

from ..errors import InputError
from .results import Posterior

__all__ = ["Enumeration", "SIS", "InferenceError"]


class InferenceError(InputError):
    """The data cannot be explained by the model (every weight vanished), or the engine cannot run."""


class _Stratified(Messenger):
    """Draws the latent sites of a particle plate by stratified inverse-CDF sampling.

    Each particle's value still has the site's prior distribution (so importance weights are
    unchanged), but the particles cover the prior evenly: the uniforms are ``(perm(n) + u_n) / N``
    with a random permutation ``perm``. Used by SIS for Categorical and Bernoulli sites.
    """

    def __init__(self, generator: torch.Generator):
        super().__init__()
        self.gen = generator

    def _pyro_sample(self, msg):
        if msg["is_observed"] or msg["value"] is not None or msg["infer"].get("enumerate") == "parallel":
            return
        fn = msg["fn"]
        if not isinstance(fn, (dist.Categorical, dist.Bernoulli)):
            return
        shape = fn.batch_shape
        if len(shape) == 0:
            return
        n_tot = int(torch.Size(shape).numel())
        perm = torch.randperm(n_tot, generator=self.gen).reshape(shape).double()
        u = (perm + torch.rand(shape, generator=self.gen, dtype=torch.float64)) / n_tot
        if isinstance(fn, dist.Categorical):
            probs = fn.probs
            if probs.dim() > 1 and all(st == 0 for st in probs.stride()[:-1]):
                # one distribution broadcast over the particles: one CDF
                cdf = torch.cumsum(probs.reshape(-1, probs.shape[-1])[0].double(), -1)
                cdf = cdf / cdf[-1]
                value = torch.searchsorted(cdf, u).clamp(max=cdf.shape[-1] - 1)
            else:
                cdf = torch.cumsum(probs.double(), -1)
                cdf = cdf / cdf[..., -1:]
                value = torch.searchsorted(cdf, u[..., None]).squeeze(-1).clamp(max=cdf.shape[-1] - 1)
        else:  # Bernoulli
            value = (u < fn.probs.double()).to(fn.probs.dtype)
        msg["value"] = value
        msg["done"] = True


def _trace(fn, enumerate_all: bool, first_dim: int, generator: torch.Generator | None = None):
    if enumerate_all:
        fn = config_enumerate(fn, default="parallel")
    elif generator is not None:
        fn = _Stratified(generator)(fn)
    return poutine.trace(poutine.enum(fn, first_available_dim=first_dim)).get_trace()


def _site_logs(trace, include_latent: bool) -> torch.Tensor:
    total = torch.zeros((), dtype=torch.float64)
    for name, site in trace.nodes.items():
        if site["type"] != "sample" or name == "iota" or type(site["fn"]).__name__ == "_Subsample":
            continue
        if site["is_observed"] or include_latent:
            total = total + site["fn"].log_prob(site["value"]).to(torch.float64)
    return total


def _flatten(model, state: dict, total: torch.Tensor, n_parent: int):
    """Flatten enumeration dims into the particle dim.

    ``total`` has batch shape ``(*E, 2 or 1, N)``; state tensors ``(*E', 1, N) + event``.
    Returns new state, log-weight increments ``(N', 2)`` and parent indices ``(N',)``.
    """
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
    batch[-2] = 2
    E = batch[:-2]
    N = batch[-1]
    tot = total.reshape([1] * (nd - total.dim()) + list(total.shape)).expand(E + [2, N])
    inc = tot.movedim(-2, -1).reshape(-1, 2)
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


def _summarise(model, state, W, t, rec, draws, gen, n_draws):
    wp = torch.logsumexp(W, -1)  # (N,)
    lz = torch.logsumexp(wp, 0)
    p_n = torch.exp(wp - lz)
    p_iota = torch.exp(torch.logsumexp(W, 0) - lz)
    sums = model.summaries(state, t)
    rec["p_intention"].append(p_iota)
    rec["p_known"].append((p_n[:, None] * sums["known"].double()).sum(0))
    rec["p_kind_side"].append((p_n[:, None, None] * sums["kind_side"].double()).sum(0))
    rec["ess"].append(float(1.0 / (p_n ** 2).sum()))
    if n_draws:
        idx = torch.multinomial(p_n.float(), n_draws, replacement=True, generator=gen)
        cond = torch.exp(W[idx] - wp[idx, None])
        iota = torch.multinomial(cond.float(), 1, generator=gen)[:, 0]
        draws["intention"].append(iota)
        draws["known"].append(sums["known"][idx])
    return lz


def _check_alive(W: torch.Tensor, model, t: int):
    if not bool(torch.isfinite(W).any()):
        ev = model.evidence
        a = int(ev.actions[t])
        raise InferenceError(f"actions[{t}]", a,
                             f"this action has probability 0 under every hypothesis of the {model.settings.perspective}/"
                             f"{model.settings.belief} model (every weight vanished); check the likelihood (does it give "
                             "-inf to some actions?) or the episode")


@dataclass
class Enumeration:
    """Exact inference: every discrete latent enumerated by Pyro, equal states merged per step.

    ``max_states`` guards against state spaces too big to enumerate (use :class:`SIS` there).
    ``draws`` equal-weight samples per step are kept for ArviZ (seeded by ``seed``).
    """

    max_states: int = 200_000
    draws: int = 200
    seed: int = 0

    name = "enumerate"

    def run(self, model, progress: bool = False) -> Posterior:
        if not isinstance(self.max_states, int) or self.max_states < 1:
            raise InputError("max_states", self.max_states, "a positive integer")
        gen = torch.Generator().manual_seed(self.seed)
        state: dict = {}
        tr = _trace(lambda: model.init(state, 1), True, -2)
        prior = tr.nodes["iota"]["fn"].log_prob(tr.nodes["iota"]["value"]).reshape(-1).double()
        state, inc, _ = _flatten(model, state, _site_logs(tr, include_latent=True), 1)
        W = prior[None, :] + inc
        state, W = self._merge(model, state, W)
        return _forward(self, model, state, W, gen, progress, exact=True)

    def _merge(self, model, state, W):
        alive = torch.isfinite(W).any(1)
        state = {k: (v[alive] if k in model.state_event_dims else v) for k, v in state.items()}
        W = W[alive]
        key = torch.cat([state["cell"].long(), state["known"].long()], 1)
        uniq, inv = torch.unique(key, dim=0, return_inverse=True)
        U = uniq.shape[0]
        if U > self.max_states:
            raise InferenceError("max_states", self.max_states,
                                 f"exact enumeration needs {U} states here; use the SIS engine or a smaller world")
        m = torch.full((U, 2), -math.inf, dtype=W.dtype).scatter_reduce(0, inv[:, None].expand(-1, 2), W, "amax")
        safe_m = torch.where(torch.isfinite(m), m, torch.zeros_like(m))
        s = torch.zeros((U, 2), dtype=W.dtype).index_add(0, inv, torch.exp(W - safe_m[inv]))
        Wm = torch.log(s) + safe_m
        first = torch.full((U,), key.shape[0], dtype=torch.long).scatter_reduce(0, inv, torch.arange(key.shape[0]), "amin")
        state = {k: (v[first] if k in model.state_event_dims else v) for k, v in state.items()}
        return state, Wm


@dataclass
class SIS:
    """Sequential importance sampling with the intention enumerated inside each particle.

    ``particles`` particles drawn from the prior (stratified); systematic resampling when the
    effective sample size drops below ``ess_threshold * particles``; when it had dropped below
    ``rejuvenate_below * particles``, ``rejuvenate`` Metropolis-Hastings moves of the model follow
    (``model.rejuvenate``, if it has one); ``seed`` fixes every random draw.
    """

    particles: int = 1000
    ess_threshold: float = 0.5
    seed: int = 0
    draws: int = 200
    rejuvenate: int = 1
    """Metropolis-Hastings moves on the latent cells after a resampling (0: none) ..."""
    rejuvenate_below: float = 0.1
    """... made when the effective sample size had fallen below this fraction of the particles."""

    name = "sis"

    def run(self, model, progress: bool = False) -> Posterior:
        if isinstance(self.particles, bool) or not isinstance(self.particles, int) or self.particles < 1:
            raise InputError("particles", self.particles, "a whole number of particles >= 1")
        if not (0.0 <= float(self.ess_threshold) <= 1.0):
            raise InputError("ess_threshold", self.ess_threshold, "a fraction in [0, 1]")
        pyro.set_rng_seed(self.seed)
        gen = torch.Generator().manual_seed(self.seed + 1)
        N = self.particles
        state: dict = {}
        tr = _trace(lambda: model.init(state, N), False, -2, gen)
        prior = tr.nodes["iota"]["fn"].log_prob(tr.nodes["iota"]["value"]).reshape(-1).double()
        state, inc, _ = _flatten(model, state, _site_logs(tr, include_latent=False), N)
        W = prior[None, :] + inc - math.log(N)
        return _forward(self, model, state, W, gen, progress, exact=False)

    def resample(self, state, W, model, gen: torch.Generator):
        N = W.shape[0]
        wp = torch.logsumexp(W, 1)
        lz = torch.logsumexp(wp, 0)
        p = torch.exp(wp - lz)
        u = (torch.rand((), generator=gen, dtype=torch.float64) + torch.arange(N, dtype=torch.float64)) / N
        idx = torch.searchsorted(torch.cumsum(p, 0), u).clamp(max=N - 1)
        state = {k: (v[idx] if k in model.state_event_dims else v) for k, v in state.items()}
        W = W[idx] - wp[idx, None] + (lz - math.log(N))
        return state, W


def _forward(engine, model, state, W, gen, progress, exact):
    from tqdm.auto import tqdm

    ev = model.evidence
    T = ev.n_steps
    rec = {"p_intention": [], "p_known": [], "p_kind_side": [], "ess": [], "log_evidence": [], "resampled": []}
    draws = {"intention": [], "known": []}
    n_draws = int(engine.draws)
    for t in tqdm(range(T), desc=f"{model.settings.perspective} ({engine.name})", unit="step",
                  disable=not progress, leave=False):
        tr = _trace(lambda: model.step(state, t), exact, -3, None if exact else gen)
        state, inc, parent = _flatten(model, state, _site_logs(tr, include_latent=exact), W.shape[0])
        W = W[parent] + inc
        _check_alive(W, model, t)
        resampled = False
        if exact:
            state, W = engine._merge(model, state, W)
        lz = _summarise(model, state, W, t, rec, draws, gen, n_draws)
        rec["log_evidence"].append(float(lz))
        if not exact:
            ess = rec["ess"][-1]
            if ess < engine.ess_threshold * W.shape[0]:
                state, W = engine.resample(state, W, model, gen)
                resampled = True
                if ess < engine.rejuvenate_below * W.shape[0] and hasattr(model, "rejuvenate"):
                    for _ in range(int(engine.rejuvenate)):
                        state, W = model.rejuvenate(state, W, t, gen)
        rec["resampled"].append(resampled)
        if exact:
            rec["ess"][-1] = float("nan")
    return Posterior.from_records(model, engine, rec, draws)
