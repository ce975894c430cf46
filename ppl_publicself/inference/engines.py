"""Inference engines: exact enumeration and sequential importance sampling (SIS).

Both run the same program (:class:`~ppl_publicself.models.TheoryOfMindModel`: ``init`` then the
pieces of ``substeps(t)`` for every step) under Pyro's enumeration handler, with one forward
algorithm. The intention is always enumerated by Pyro (at dim -2), so every particle carries an
exact log-weight per intention (Rao-Blackwellisation); where the model enumerates more static
hypotheses there (``model.n_hypotheses``: intention x rationality, see
:mod:`ppl_publicself.models.tom`), one per hypothesis, summed per intention for the results. Every other discrete site of a step (which
fruit is noticed, and where) is *expanded*: each particle is replaced by its successors, one per
value of the site, weighted by the site's probability; after the step's observed action weights
them, equal states are merged (their weights summed) and states of probability exactly zero
dropped. The two engines differ in what they do when the states outgrow a budget:

* :class:`Enumeration` never drops a state of positive probability: it is exact, and raises an
  :class:`InferenceError` that gives the state count when the budget (``max_states``) is exceeded.
* :class:`SIS` keeps at most ``particles`` states: when there are more, it resamples them down by
  Fearnhead and Clifford's (2003) optimal resampling (states heavier than a threshold ``kappa`` are
  kept with their weight, the others survive with probability ``weight / kappa`` and then carry
  ``kappa``; systematic, in order of each state's P(intention)), which is unbiased and leaves the
  answer exact whenever the states fit; by default one population per hypothesis, and half of the
  selection mass spread over the model's strata (kinds of explanation), see :class:`SIS`. Because
  the successors are weighted by the current action *before* resampling, the proposal is fully
  adapted to it. The error comes from the replicate populations' jackknife; with the earlier
  shared population, every state remembers the random choices it survived, which gives each
  step's Monte Carlo standard error from the one run (:class:`_Lineage`).

Where the model declares groups of exchangeable fruits (:meth:`TheoryOfMindModel.exchangeable`:
fruits of one kind that the subject has seen alike so far), both engines keep each group's cells
sorted, so that the states that differ only in how the group's fruits are numbered are one state
(an exact lumping); when the evidence tells a group's fruits apart, every lumped state is
expanded back into its orderings with equal weights.

Pyro's own ``SMCFilter`` is not used: it does not support enumeration, and under
``poutine.enum`` it gives silently wrong weights.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import pyro.distributions as dist
import torch
from pyro import poutine
from pyro.infer import config_enumerate
from pyro.poutine.messenger import Messenger

from .._checks import SEED_MAX, whole
from ..errors import InputError
from .interface import RECORD_KEYS, check_model
from .results import Posterior

__all__ = ["Enumeration", "SIS", "InferenceError"]


class InferenceError(InputError):
    """The data cannot be explained by the model (every weight vanished), or the engine cannot run."""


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


def _fc_values(probs: torch.Tensor, M: int, gen: torch.Generator):
    """Fearnhead-Clifford choice of ``M`` values in every row of ``probs`` (N, K): the values
    ``(M, N)`` in increasing order and their log-weight corrections ``(M, N)`` (see
    :class:`_PartialExpand`)."""
    q = probs / probs.sum(-1, keepdim=True)
    N, K = q.shape
    top, top_i = torch.topk(q, M, dim=-1)  # (N, M), heaviest first
    r = torch.arange(M)
    tail = (1.0 - (torch.cumsum(top, -1) - top)).clamp(min=0.0)  # mass of the r-th heaviest and lighter
    kap_r = tail / (M - r).to(q.dtype)
    ok = (top < kap_r) & (top > 0)
    first = torch.where(ok.any(-1), torch.argmax(ok.to(torch.int8), -1), torch.full((N,), M))  # sure values
    kap = kap_r.gather(-1, first.clamp(max=M - 1)[:, None])[:, 0]
    sure = torch.zeros(N, K, dtype=torch.bool)
    sure.scatter_(-1, top_i, r[None, :] < first[:, None])
    sure &= q > 0
    light = ~sure & (q > 0)
    k_s = torch.where(first < M, kap, torch.ones_like(kap))
    lq = torch.where(light, q, torch.zeros_like(q)) / k_s[:, None]
    cs = torch.cumsum(lq, -1)
    u = torch.rand(N, 1, generator=gen, dtype=q.dtype)
    chosen = light & (torch.floor(cs - u) > torch.floor(cs - lq - u))
    keep = sure | chosen
    # the kept values of every row first, in increasing order; a row with fewer than M keeps
    # fills its slots with weight zero
    order = torch.argsort((~keep).to(torch.int8), dim=-1, stable=True)[:, :M]
    kept = keep.gather(-1, order)
    qv = q.gather(-1, order)
    corr = torch.where(chosen.gather(-1, order), torch.log(k_s)[:, None] - torch.log(qv), torch.zeros_like(qv))
    corr = torch.where(kept, corr, torch.full_like(corr, -math.inf))
    return order.T.contiguous(), corr.T.contiguous()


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


def _n_hyp(model) -> int:
    """How many hypotheses the model enumerates at dim -2."""
    return int(model.n_hypotheses)


def _hyp_group(model) -> torch.Tensor:
    """(K,) the answer (group) of each enumerated hypothesis (the intention, for the fruit field)."""
    return model.hypothesis_group


def _n_groups(model) -> int:
    return int(_hyp_group(model).max()) + 1


def _by_group(model, W: torch.Tensor) -> torch.Tensor:
    """(N, Q) log-weights per answer (the hypotheses' columns summed); ``W`` itself where every
    hypothesis is its own answer."""
    hi = _hyp_group(model)
    Q = _n_groups(model)
    if W.shape[-1] == Q and bool((hi == torch.arange(Q)).all()):
        return W
    return torch.stack([torch.logsumexp(W[..., hi == i], -1) for i in range(Q)], -1)


def _lse(W: torch.Tensor) -> torch.Tensor:
    """log of each row's total weight (``logaddexp`` of the two columns, as before there were more)."""
    return torch.logaddexp(W[:, 0], W[:, 1]) if W.shape[1] == 2 else torch.logsumexp(W, 1)


def _group(island: torch.Tensor, parts: list, radix: int | None):
    """Group rows with equal (island, state): the group index of every row (groups sorted by key)
    and the number of groups. Small integer states are packed into one int64 key (fast)."""
    cols = torch.cat(parts, 1) if parts else torch.zeros(len(island), 0, dtype=torch.long)
    n_cols = cols.shape[1]
    n_isl = int(island.max()) + 1 if len(island) else 1
    if radix is not None and n_cols * math.log2(max(radix, 2)) + math.log2(n_isl) < 62:
        key = island.clone()
        for j in range(n_cols):
            key = key * radix + cols[:, j]
        uniq, inv = torch.unique(key, return_inverse=True)
    else:
        uniq, inv = torch.unique(torch.cat([island[:, None], cols], 1), dim=0, return_inverse=True)
    return inv, int(uniq.shape[0])


class _Lineage:
    """The random choices of one SIS run, for its single-run standard error.

    A random choice keeps a state with some probability ``pi < 1`` and then reweights it by
    ``1 / pi`` (a state that survives resampling by chance, or an importance-sampled value of a
    site). Each such keep gets a slot holding ``1 - pi`` (slot 0 holds 0: kept for sure), and
    every particle records, for every random event so far, the slot of its ancestor there
    (``anc``, (N, S)). The variance of an estimate is then estimated by Horvitz-Thompson over
    the slots, with ``g`` a slot's share of the linearised estimate (the sum over its
    descendants): as a resampling is systematic (a fixed number of keeps, drawn in order), by
    successive differences of the shares of each event's keeps in their order,
    ``n / (2 (n - 1)) sum (1 - pi) (g_k - g_{k-1})**2`` (Wolter's estimator), and ``(1 - pi) g**2``
    for an event of one keep: the genealogy variance estimators of Chan and Lai (2013) and Lee
    and Whiteley (2018), carried over to unequal-probability resampling. Merged states keep, per
    event, the slot of their dominant random ancestor (see :meth:`merge`)."""

    def __init__(self):
        self.slots = [torch.zeros(1, dtype=torch.float64)]
        self.events = [torch.zeros(1, dtype=torch.long)]
        self.size, self.n_events = 1, 1

    def event(self, pts, one_minus_pi: torch.Tensor, rank: torch.Tensor | None = None) -> None:
        """Record one random event: ``one_minus_pi`` (N,) for the particles ``pts`` now hold,
        and ``rank`` (N,), the order in which the keeps were drawn (systematic sampling)."""
        col = torch.zeros(len(one_minus_pi), dtype=torch.long)
        rnd = one_minus_pi > 0
        n = int(rnd.sum())
        if n == 0:
            return
        where = torch.nonzero(rnd).flatten()
        if rank is not None:
            where = where[torch.argsort(rank[where], stable=True)]
        col[where] = torch.arange(self.size, self.size + n)
        one_minus_pi = one_minus_pi.clone()
        one_minus_pi[rnd] = one_minus_pi[where]
        self.slots.append(one_minus_pi[rnd].to(torch.float64))
        self.events.append(torch.full((n,), self.n_events, dtype=torch.long))
        self.n_events += 1
        self.size += n
        anc = torch.cat([pts.anc, col[:, None]], 1)
        frac = torch.cat([pts.frac, rnd.to(torch.float64)[:, None]], 1)
        live = (anc != 0).any(0)  # forget events no live particle descends from by chance
        pts.anc, pts.frac = (anc, frac) if bool(live.all()) else (anc[:, live], frac[:, live])

    @staticmethod
    def merge(p, inv: torch.Tensor, U: int, anc: torch.Tensor, frac: torch.Tensor):
        """Lineage of merged states (groups ``inv`` of ``p``): in every column, the slot of the
        member with the most weight from a random keep there, charged with the weight of the
        members from that slot plus, in quadrature, the weight of those from other slots (as if
        those other keeps had no other descendants)."""
        # anc, frac: the lineage of each group's first member (right for groups of one). A slot
        # of 0 (kept for sure) always has frac 0, so w * frac is the weight from random keeps
        count = torch.bincount(inv, minlength=U)
        multi = count[inv] > 1  # members of groups of two or more
        rows = torch.nonzero(multi).flatten()
        inv_m = inv[rows]  # groups indexed as in the output (rows of singletons stay as taken)
        Wm = p.W[rows]
        wp = _lse(Wm)
        top = torch.full((U,), -math.inf, dtype=wp.dtype).scatter_reduce(0, inv_m, wp, "amax")
        w = torch.exp(wp - top[inv_m])  # member weight relative to the group's heaviest
        wt = torch.zeros(U, dtype=w.dtype).index_add(0, inv_m, w)
        a = p.anc[rows]
        val = w[:, None] * p.frac[rows]  # (M, S)
        S = val.shape[1]
        at = inv_m[:, None].expand(-1, S)
        best = torch.full((U, S), -1.0, dtype=val.dtype).scatter_reduce(0, at, val, "amax")
        is_best = (val >= best[inv_m]) & (val > 0)
        slot = torch.zeros(U, S, dtype=torch.long).scatter_reduce(0, at, torch.where(is_best, a, 0), "amax")
        same_v = torch.where(a == slot[inv_m], val, 0.0)
        other = val - same_v
        both = torch.zeros(U, 2 * S, dtype=val.dtype).index_add(0, inv_m, torch.cat([same_v, other * other], 1))
        lin, sq = both[:, :S], both[:, S:]
        many = count > 1
        anc = torch.where(many[:, None], slot, anc)
        frac = torch.where(many[:, None], torch.sqrt(lin * lin + sq) / torch.where(wt > 0, wt, 1.0)[:, None], frac)
        return anc, frac

    def variance(self, anc: torch.Tensor, frac: torch.Tensor, contrib: torch.Tensor) -> float:
        """Estimated variance of ``sum(contrib)`` over the run's random events."""
        if anc.shape[1] == 0:
            return 0.0
        g = torch.zeros(self.size, dtype=torch.float64).index_add(
            0, anc.reshape(-1), (frac * contrib[:, None]).reshape(-1))
        if len(self.slots) > 1:  # keep one tensor of slots
            self.slots, self.events = [torch.cat(self.slots)], [torch.cat(self.events)]
        omp, ev = self.slots[0], self.events[0]
        # systematic sampling keeps a fixed number of states, in order: successive differences
        # of the shares within an event (Wolter's estimator); an event of one keep: its share
        n = torch.bincount(ev, minlength=self.n_events).to(torch.float64)
        same = ev[1:] == ev[:-1]
        d = g[1:] - g[:-1]
        pair = torch.where(same, 0.5 * (omp[1:] + omp[:-1]) * d * d, torch.zeros_like(d))
        per = torch.zeros(self.n_events, dtype=torch.float64).index_add(0, ev[1:], pair)
        single = torch.zeros(self.n_events, dtype=torch.float64).index_add(0, ev, omp * g * g)
        v = torch.where(n > 1, per * n / (2.0 * (n - 1.0).clamp(min=1.0)), single)
        return float(v.sum())


class _Particles:
    """Weighted states: ``state`` tensors (N, ...), log-weights ``W`` (N, K) per hypothesis (the
    intention, or intention x rationality; columns as the model enumerates them), the
    island ``island`` (N,) each belongs to, and the lineage slots ``anc`` (N, S) of its
    ancestors (see :class:`_Lineage`)."""

    def __init__(self, model, state, W, island, anc=None, frac=None):
        self.model, self.state, self.W, self.island = model, state, W, island
        self.anc = anc if anc is not None else torch.zeros(len(island), 0, dtype=torch.long)
        self.frac = frac if frac is not None else torch.zeros(len(island), 0, dtype=torch.float64)

    def __len__(self):
        return self.W.shape[0]

    def take(self, idx):
        m = self.model.state_event_dims
        state = {k: (v[idx] if k in m else v) for k, v in self.state.items()}
        return _Particles(self.model, state, self.W[idx], self.island[idx], self.anc[idx], self.frac[idx])

    def apply(self, sub, partial=None, lineage=None):
        """Expand every particle by ``sub`` (a Substep) into its successors (all values of its
        site, or the values ``partial`` picks) and weight them; equal states are left apart for
        the caller to merge (:meth:`merge`, :meth:`sort_groups`)."""
        m = self.model.state_event_dims
        active = sub.active(self.state)
        if active is None:
            part, rest = self, None
        else:
            if not bool(active.any()):
                return self
            part = self.take(torch.nonzero(active).flatten())
            rest = self.take(torch.nonzero(~active).flatten()) if not bool(active.all()) else None
        if partial is None and int(part.island.max()) > 0:
            keys = [part.state[k].reshape(len(part), -1).long() for k in sorted(m)]
            # a full expansion is deterministic: run it once per distinct state, shared by the islands
            u_of, U = _group(torch.zeros_like(part.island), keys, getattr(self.model, "state_radix", None))
            rep = torch.full((U,), len(part), dtype=torch.long).scatter_reduce(0, u_of, torch.arange(len(part)), "amin")
        else:
            u_of, U, rep = torch.arange(len(part)), len(part), None
        uniq_state = dict(part.state) if rep is None else {k: (v[rep] if k in m else v) for k, v in part.state.items()}
        sub_state = dict(uniq_state)
        tr = _trace(lambda: sub.fn(sub_state), -3, partial)
        new, inc, parent = _flatten(self.model, sub_state, _site_logs(tr, partial and partial.corrections,
                                                                     self.model.hypothesis_site), U)
        if rep is not None:
            # successors of distinct state u, handed to every particle whose state is u
            order = torch.argsort(parent, stable=True)
            cnt = torch.bincount(parent, minlength=U)
            start = torch.cumsum(cnt, 0) - cnt
            n_succ = cnt[u_of]
            p_rep = torch.repeat_interleave(torch.arange(len(part)), n_succ)
            offs = torch.arange(len(p_rep)) - (torch.cumsum(n_succ, 0) - n_succ)[p_rep]
            j = order[start[u_of[p_rep]] + offs]
            new = {k: (v[j] if k in m else v) for k, v in new.items()}
            inc, parent = inc[j], p_rep
        out = _Particles(self.model, new, part.W[parent] + inc, part.island[parent], part.anc[parent],
                         part.frac[parent])
        omp = None
        if lineage is not None and partial is not None:
            # importance-sampled values of a partially expanded site: kept with pi = exp(-correction)
            c = [v.reshape(-1) for v in partial.corrections.values() if v.dim() and v.numel() == len(out)]
            if c:
                c = c[0]
                omp = torch.where(c > 0, -torch.expm1(-c.clamp(min=0.0)), torch.zeros_like(c))
                # a systematic draw in each parent, in the order of the values: rank by parent, then value
                j = torch.arange(len(c))
                rank = (j % U) * (len(c) // U) + j // U
        if rest is not None:
            out = _Particles(self.model, {k: (torch.cat([rest.state[k], out.state[k]]) if k in m else v)
                                          for k, v in out.state.items()},
                             torch.cat([rest.W, out.W]), torch.cat([rest.island, out.island]),
                             torch.cat([rest.anc, out.anc]), torch.cat([rest.frac, out.frac]))
            if omp is not None:
                omp = torch.cat([torch.zeros(len(rest), dtype=omp.dtype), omp])
                rank = torch.cat([torch.zeros(len(rest), dtype=rank.dtype), rank + 1])
        if omp is not None:
            lineage.event(out, omp, rank)
        if sub.branching == 1:  # a factor or an observation: states unchanged, only weights
            alive = torch.isfinite(out.W).any(1)
            return out if bool(alive.all()) else out.take(torch.nonzero(alive).flatten())
        return out

    def sort_groups(self, groups):
        """Keep the columns of every exchangeable group sorted (the lumped state), and merge."""
        if not groups or len(self) == 0:
            return self.merge()
        key = self.model.lumped_key
        cell = self.state[key].clone()
        for g in groups:
            idx = list(g)
            cell[:, idx] = torch.sort(cell[:, idx], -1).values
        out = _Particles(self.model, {**self.state, key: cell}, self.W, self.island, self.anc, self.frac)
        return out.merge()

    def unlump(self, before, after):
        """Undo the lumping of the groups in ``before`` that are no longer groups in ``after``:
        a lumped state stands for every ordering of its group's cells with equal weight."""
        import itertools

        out = self
        for g in before:
            if g in after:
                continue
            key = self.model.lumped_key
            perms = list(itertools.permutations(range(len(g))))
            cell = out.state[key]
            copies = []
            for perm in perms:
                c = cell.clone()
                c[:, list(g)] = cell[:, [g[i] for i in perm]]
                copies.append(c)
            n = len(out)
            out = _Particles(self.model, {**out.state, key: torch.cat(copies)},
                             out.W.repeat(len(perms), 1) - math.log(len(perms)), out.island.repeat(len(perms)),
                             out.anc.repeat(len(perms), 1), out.frac.repeat(len(perms), 1))
            assert len(out) == n * len(perms)
        return out.sort_groups(after) if after else out.merge()

    def merge(self):
        """Drop states of probability zero; sum the weights of equal states within an island."""
        alive = torch.isfinite(self.W).any(1)
        p = self.take(torch.nonzero(alive).flatten()) if not bool(alive.all()) else self
        if len(p) == 0:
            return p
        inv, U = _group(p.island, [p.state[k].reshape(len(p), -1).long() for k in sorted(self.model.state_event_dims)],
                        getattr(self.model, "state_radix", None))
        if U == len(p):
            order = torch.empty(U, dtype=torch.long)
            order[inv] = torch.arange(U)
            return p.take(order)
        W = p.W
        K = W.shape[1]
        m = torch.full((U, K), -math.inf, dtype=W.dtype).scatter_reduce(0, inv[:, None].expand(-1, K), W, "amax")
        safe_m = torch.where(torch.isfinite(m), m, torch.zeros_like(m))
        s = torch.zeros((U, K), dtype=W.dtype).index_add(0, inv, torch.exp(W - safe_m[inv]))
        first = torch.full((U,), len(p), dtype=torch.long).scatter_reduce(0, inv, torch.arange(len(p)), "amin")
        out = p.take(first)
        out.W = torch.log(s) + safe_m
        if p.anc.shape[1]:
            out.anc, out.frac = _Lineage.merge(p, inv, U, out.anc, out.frac)
        return out

    def prune(self, per_island: int, gen: torch.Generator, n_islands: int, lineage=None, defensive: bool = False,
              strata_share: float = 0.0):
        """Fearnhead-Clifford resampling of every island down to ``per_island`` states.

        Within an island with normalised weights ``p``, ``kappa`` solves
        ``sum_i min(1, p_i / kappa) = per_island``; states with ``p_i >= kappa`` stay as they are,
        the others survive by systematic sampling with probability ``p_i / kappa`` and then weigh
        ``kappa``. Unbiased; each state kept at most once; one uniform per island from ``gen``.

        ``defensive``: ``p`` is instead the mean of the intentions' own posteriors over the states
        (``W[:, k]`` normalised over the island), and a state kept by chance is reweighted by
        ``kappa / p_i``: still unbiased, and each intention keeps states of its own however
        unlikely it is (an intention that later observations revive finds its hypotheses).

        ``strata_share``: that share of every island's selection mass is spread equally over the
        model's strata present in the island (:meth:`TheoryOfMindModel.strata`: which fruits the
        belief holds), within a stratum in proportion to ``p``; a state kept by chance is still
        reweighted by ``kappa / p_i`` of that mixture, so the resampling stays unbiased. A stratum
        whose states are unlikely now (the actor has not noticed a fruit it could see) keeps
        representatives, and when later actions favour it (the actor ignores that fruit) its
        states are there to be weighted up, instead of lost for good.
        """
        counts = torch.bincount(self.island, minlength=n_islands)
        u_isl = torch.rand(n_islands, generator=gen, dtype=torch.float64)
        if int(counts.max()) <= per_island:
            return self, False
        M = per_island
        wp = torch.logsumexp(self.W, 1)
        isl = self.island
        zmax = torch.full((n_islands,), -math.inf, dtype=wp.dtype).scatter_reduce(0, isl, wp, "amax")
        e = torch.exp(wp - zmax[isl])
        tot = torch.zeros(n_islands, dtype=wp.dtype).index_add(0, isl, e)
        if not defensive:
            p = e / tot[isl]
        else:
            K = self.W.shape[1]
            zc = torch.full((n_islands, K), -math.inf, dtype=wp.dtype).scatter_reduce(
                0, isl[:, None].expand(-1, K), self.W, "amax")
            zc = torch.where(torch.isfinite(zc), zc, torch.zeros_like(zc))
            ec = torch.exp(self.W - zc[isl])
            tc = torch.zeros(n_islands, K, dtype=wp.dtype).index_add(0, isl, ec)
            pc = ec / torch.where(tc > 0, tc, torch.ones_like(tc))[isl]
            p = pc.sum(1) / (tc > 0).sum(1).clamp(min=1)[isl].to(pc.dtype)
        if strata_share > 0.0:
            p = (1.0 - strata_share) * p + strata_share * _by_stratum(self.model, self.state, p, isl, n_islands)
        order = torch.argsort(isl.double() * 4.0 + (1.0 - p), stable=True)  # by island, heaviest first
        ps, gi = p[order], isl[order]
        start = torch.cumsum(counts, 0) - counts
        rank = torch.arange(len(ps)) - start[gi]
        csum = torch.cumsum(ps, 0)
        base = torch.where(start > 0, csum[(start - 1).clamp(min=0)], torch.zeros_like(tot))
        incl = csum - base[gi]  # inclusive cumulative weight within the island
        tail = 1.0 - (incl - ps)  # sum of this and lighter states of the island
        big = counts[gi] > M
        kap_r = tail / (M - rank).clamp(min=1).to(ps.dtype)
        ok = big & (rank < M) & (ps < kap_r)
        first = torch.full((n_islands,), M, dtype=torch.long).scatter_reduce(
            0, gi, torch.where(ok, rank, torch.full_like(rank, M)), "amin")
        first = first.clamp(max=M - 1)
        kap = torch.zeros(n_islands, dtype=ps.dtype).scatter_reduce(
            0, gi, torch.where(rank == first[gi], kap_r, torch.zeros_like(kap_r)), "amax")
        sure = ~big | (rank < first[gi])
        # systematic selection among the lighter states (strata of width kappa, offset u kappa),
        # taken in order of each state's P(intention): the survivors are stratified over it. The
        # order runs from the less to the more likely intention overall (so that swapping the
        # intentions' roles gives the same selection, bit for bit)
        light = ~sure
        d = _lead_margin(self.model, self.W)
        pa = torch.sigmoid(d).nan_to_num(0.5)[order]
        o2 = torch.argsort(gi.double() * 4.0 + torch.where(light, 1.0 + pa, torch.zeros_like(pa)), stable=True)
        lp = torch.where(light, ps, torch.zeros_like(ps))[o2]
        cs = torch.cumsum(lp, 0)
        base = torch.where(start > 0, cs[(start - 1).clamp(min=0)], torch.zeros_like(tot))
        rest_cum = torch.empty_like(cs)
        rest_cum[o2] = cs - base[gi[o2]]
        k_g = torch.where(kap[gi] > 0, kap[gi], torch.ones_like(ps))
        hi = torch.floor(rest_cum / k_g - u_isl[gi])
        lo = torch.floor((rest_cum - ps) / k_g - u_isl[gi])
        chosen = light & (hi > lo)
        keep = sure | chosen
        shift = torch.where(chosen, torch.log(k_g) - torch.log(ps), torch.zeros_like(ps))
        idx = order[keep]
        srt = torch.argsort(idx)
        out = self.take(idx[srt])
        out.W = out.W + shift[keep][srt][:, None]
        if lineage is not None:
            # a state kept by chance survived with pi = p / kappa
            rank2 = torch.empty_like(o2)
            rank2[o2] = torch.arange(len(o2))
            lineage.event(out, torch.where(chosen, 1.0 - ps / k_g, torch.zeros_like(ps))[keep][srt], rank2[keep][srt])
        return out, True


def _lead_margin(model, W: torch.Tensor) -> torch.Tensor:
    """(N,) each state's log-odds of the answer that leads overall against the others (for two
    answers tied overall, the absolute log-odds): the order of the systematic selection, so that
    swapping the answers' roles gives the same selection, bit for bit."""
    Wi = _by_group(model, W)
    tot = torch.logsumexp(Wi, 0)
    top = torch.topk(tot, min(2, len(tot))).values
    lead_i = int(torch.argmax(tot))
    rest = torch.cat([Wi[:, :lead_i], Wi[:, lead_i + 1:]], 1)
    d = Wi[:, lead_i] - torch.logsumexp(rest, 1) if rest.shape[1] != 1 else Wi[:, lead_i] - rest[:, 0]
    return d.abs() if len(top) == 2 and bool(top[0] == top[1]) else d


def _by_stratum(model, state: dict, p: torch.Tensor, isl: torch.Tensor, n_islands: int) -> torch.Tensor:
    """The selection measure that gives every stratum present in an island the same mass (each
    island's sums to 1), spread within the stratum in proportion to ``p``; ``p`` itself for a
    model that declares no strata."""
    fn = getattr(model, "strata", None)
    if fn is None:
        return p
    lab = fn(state).long()
    lab = lab - lab.min()
    span = int(lab.max()) + 1
    key, kinv = torch.unique(isl.long() * span + lab, return_inverse=True)  # one int64 key (1-D unique is fast)
    mass = torch.zeros(len(key), dtype=p.dtype).index_add(0, kinv, p)
    m = mass[kinv]
    share = torch.where(m > 0, p / torch.where(m > 0, m, torch.ones_like(m)), torch.zeros_like(p))
    # a stratum with no mass at all (every state dead) gets none: the others share the island's
    live = torch.zeros(n_islands, dtype=p.dtype).index_add(0, key // span, (mass > 0).to(p.dtype))
    return share / live.clamp(min=1.0)[isl]


def _check_alive(particles, model, t: int, lost: bool = False):
    if len(particles) == 0 or not bool(torch.isfinite(particles.W).any()):
        field, value = model.observation(t)
        if lost:
            raise InferenceError(field, value,
                                 f"SIS lost every hypothesis that explains step {t} of the {model.name} model: the ones "
                                 "left were contradicted (by the evidence or the subject's own view) and those that "
                                 "explain it were resampled away earlier; use more particles or exact enumeration "
                                 "(inference.Enumeration)")
        raise InferenceError(field, value,
                             f"this evidence has probability 0 under every hypothesis of the {model.name} model (every "
                             "weight vanished); check the likelihood (does it give -inf to some actions?) or the episode")


def _summarise(model, pts, t, rec, draws, gen, n_draws, n_islands, exact, lineage, groups, replicates=None,
               possible=None):
    W = pts.W
    wp = torch.logsumexp(W, -1)  # (N,)
    lz = torch.logsumexp(wp, 0)
    p_n = torch.exp(wp - lz)
    p_hyp = torch.exp(torch.logsumexp(W, 0) - lz)
    K = W.shape[1]
    Q = _n_groups(model)
    hg = _hyp_group(model)
    p_iota = p_hyp if K == Q and bool((hg == torch.arange(Q)).all()) else \
        torch.zeros(Q, dtype=p_hyp.dtype).index_add(0, hg, p_hyp)
    sums = model.summaries(pts.state, t)
    rec["p_hypothesis"].append(p_hyp)
    rec["p_intention"].append(p_iota)
    hr = getattr(model, "hypothesis_rationality", None)
    G = 1 if hr is None else int(hr.max()) + 1
    rec["p_rationality"].append(torch.ones(1, dtype=p_hyp.dtype) if G == 1 else
                                torch.zeros(G, dtype=p_hyp.dtype).index_add(0, hr, p_hyp))
    if "goal" in sums:  # P(action t goal-directed): the hypotheses' shares, weighted by their posteriors
        post = torch.exp(W - lz)
        rec["p_goal_directed"].append(float((post * sums["goal"]).sum()))
    else:
        rec["p_goal_directed"].append(1.0)
    Wi = _by_group(model, W)
    lumped = getattr(model, "lumped_summaries", ())
    means = {}
    for key, v in sums.items():
        if key == "goal":
            continue
        v = v.double()
        mean = (p_n.reshape((-1,) + (1,) * (v.dim() - 1)) * v).sum(0)
        if key in lumped:
            for g in groups:  # a lumped state stands for every ordering of its group
                mean[list(g)] = mean[list(g)].mean()
        means[key] = mean
    rec["means"].append(means)
    rec["ess"].append(float(1.0 / (p_n ** 2).sum()))
    rec["states"].append(len(pts))
    if replicates is not None:
        se, n_eff = _jackknife(model, pts, wp - lz, n_islands, replicates, possible)
        rec["se"].append(se)
        rec["islands_eff"].append(n_eff)
    elif n_islands > 1:
        # islands are independent estimators: delta-method standard error of the ratio sum X / sum Y
        x = torch.zeros(n_islands, dtype=W.dtype).index_add(0, pts.island, torch.exp(Wi[:, 0] - lz))
        y = torch.zeros(n_islands, dtype=W.dtype).index_add(0, pts.island, p_n)
        p_hat = float(p_iota[0])
        se = math.sqrt(float(((x - p_hat * y) ** 2).sum()) * n_islands / (n_islands - 1))
        rec["se"].append(se)
    elif lineage is not None:
        # one population: the genealogy estimate of the variance of the ratio (delta method)
        e = torch.exp(Wi - lz)
        p_hat = float(p_iota[0])
        rec["se"].append(math.sqrt(max(lineage.variance(pts.anc, pts.frac, e[:, 0] - p_hat * e.sum(1)), 0.0)))
    else:
        rec["se"].append(0.0 if exact else float("nan"))
    if replicates is None:
        rec["islands_eff"].append(float("nan"))
    if n_draws:
        idx = torch.multinomial(p_n.float(), n_draws, replacement=True, generator=gen)
        cond = torch.exp(W[idx] - wp[idx, None])
        iota = torch.multinomial(cond.float(), 1, generator=gen)[:, 0]
        if not (K == Q and bool((hg == torch.arange(Q)).all())):
            iota = hg[iota]
        draws["intention"].append(iota)
        for key in lumped:
            known = sums[key][idx]
            for g in groups:  # each draw gets one of its group's orderings at random
                perm = torch.argsort(torch.rand(n_draws, len(g), generator=gen), -1)
                known[:, list(g)] = known[:, list(g)].gather(1, perm)
            draws.setdefault(key, []).append(known)
    return lz


def _split(pts, model, K: int, R: int) -> "_Particles":
    """One population holding every hypothesis's weight, split into ``K * R`` islands: island
    ``h * R + r`` holds every state with hypothesis ``h``'s weight only, divided by ``R``."""
    n, J = len(pts), K * R
    m = model.state_event_dims
    idx = torch.arange(n).repeat(J)
    isl = torch.arange(J).repeat_interleave(n)
    own = (isl // R)[:, None] == torch.arange(K)[None, :]
    W = torch.where(own, pts.W[idx] - math.log(R), torch.full((), -math.inf, dtype=pts.W.dtype))
    return _Particles(model, {k: (v[idx] if k in m else v) for k, v in pts.state.items()}, W, isl).merge()


@functools.lru_cache(maxsize=None)
def _t_factor(R: int) -> float:
    """``t_{R-1}(0.99865) / 3``: the factor that makes three standard errors estimated from ``R``
    replicates a 99.73% interval (Student's t with ``R - 1`` degrees of freedom)."""
    from scipy.special import stdtrit  # Student's t quantile (scipy.stats costs seconds to import)

    return float(stdtrit(R - 1, 0.99865)) / 3.0


def _jackknife(model, pts, log_p: torch.Tensor, n_islands: int, replicates: int,
               possible: torch.Tensor | None = None) -> tuple[float, float]:
    """Standard error of the posterior's hypothesis probabilities from ``R = replicates``
    independent replicates, and the effective number of replicates behind the answer.

    With per-hypothesis populations, island ``j`` holds replicate ``r = j % R`` of hypothesis
    ``h = j // R``, and its total weight ``A[r, h]`` is an unbiased estimate of ``prior_h Z_h / R``:
    the pooled P(apple) is ``sum_r A[r, apple hypotheses] / sum_r A[r, all]``. Its variance is
    estimated by the delete-one jackknife over the replicates, ``(R - 1) / R sum_r (P_(r) -
    mean)**2``, which sees a replicate that carries the answer alone (the delta method, linearised
    at the pooled answer, does not). With a rationality grid the same is done for every
    P(rationality = beta), and the largest of these errors is returned: every hypothesis
    probability the posterior reports is then within it. A leave-one-out answer with no weight at
    all counts as 0.5 (nothing known). The effective number of replicates is
    ``(sum_r w_r)**2 / sum_r w_r**2`` of each intention's replicate weights ``w_r``, the smaller of
    the two intentions' (among those with posterior above 0.001).

    A variance estimated from ``R`` replicates is itself uncertain (``R - 1`` degrees of freedom),
    so the standard error returned is the jackknife's times ``t_{R-1}(0.99865) / 3``: three of
    them then make a 99.73% interval, as three exact standard errors would (with 8 replicates,
    1.51 times the jackknife's). It is capped at 0.5 (three of them then span [0, 1]).

    A hypothesis of positive prior (``possible``) whose every population died, while another
    hypothesis's survive, was lost by the resampling, not refuted: the layout evidence (the
    subject's view) does not depend on the hypothesis and the likelihood gives every action a
    positive probability, so the states that explain the others explain it too, with positive
    weight. Its zero is then no answer, and the error is 0.5."""
    R = replicates
    K = n_islands // R
    A = torch.zeros(n_islands, dtype=log_p.dtype).index_add(0, pts.island, torch.exp(log_p)).reshape(K, R).T
    tot = A.sum()
    inten = _hyp_group(model)
    Q = _n_groups(model)
    if R < 2 or not float(tot) > 0:
        return float("nan"), float(R)
    # the reported hypothesis probabilities as indicator columns over the K hypotheses (with two
    # answers, one of them says it all)
    cols = [inten == q for q in range(max(Q - 1, 1))]
    hr = getattr(model, "hypothesis_rationality", None)
    if hr is not None and int(hr.max()) > 0:
        cols += [hr == g for g in range(int(hr.max()) + 1)]
    if possible is not None and bool((possible & (A.sum(0) == 0)).any()):
        return 0.5, 0.0
    M = torch.stack(cols, 1).to(A.dtype)  # (K, Q)
    num = (A @ M).sum(0)[None, :] - A @ M  # (R, Q): the quantities' weight without replicate r
    den = (tot - A.sum(1))[:, None]
    loo = torch.where(den > 0, num / torch.where(den > 0, den, torch.ones_like(den)), torch.full_like(num, 0.5))
    # replicates that agree to the bit (every state held: exact) give exactly 0
    same = (loo == loo[:1]).all(0)
    var = torch.where(same, torch.zeros(()), (R - 1) / R * ((loo - loo.mean(0)) ** 2).sum(0)) * _t_factor(R) ** 2
    B = torch.stack([A[:, inten == i].sum(1) for i in range(Q)], 1)  # (R, Q) per answer
    n_eff = [float(B[:, i].sum() ** 2 / (B[:, i] ** 2).sum()) for i in range(Q) if float(B[:, i].sum() / tot) > 1e-3]
    # an error above 0.5 says no more than 0.5 does (three of them span [0, 1]): capped there
    return min(math.sqrt(max(float(var.max()), 0.0)), 0.5), min(n_eff) if n_eff else float(R)


def _groups(model, t: int) -> list:
    """The model's groups of exchangeable fruits at step ``t`` (none if it declares none)."""
    fn = getattr(model, "exchangeable", None)
    return fn(t) if fn is not None else []


def _one_thread(fn):
    """Run ``fn()`` on one torch thread: the forward algorithm's tensors are small and many, where
    threads cost more than they give, and one thread makes the bits independent of the machine's cores."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return fn()
    finally:
        torch.set_num_threads(threads)


def _stream(seed: int, *key: int) -> torch.Generator:
    """An independent random stream for ``(seed, *key)`` (SeedSequence-spawned): resampling at
    each effort level and the equal-weight draws never share a generator."""
    import numpy as np

    state = np.random.SeedSequence([seed, *key]).generate_state(2, dtype=np.uint32)
    return torch.Generator().manual_seed(int(state[0]) << 32 | int(state[1]))


def _forward(engine, model, progress: bool, *, exact: bool, n_islands: int, per_island: int | None,
         max_candidates: int, max_expand: int, gen: torch.Generator, site_values: int | None = None,
         expand_budget: int | None = None, defensive: bool = False, replicates: int | None = None,
         draw_gen: torch.Generator | None = None, desc: str = "", strata_share: float = 0.0):
    """One pass of the forward algorithm; returns its per-step records and draws.

    ``replicates=R`` (SIS) gives every enumerated hypothesis ``R`` populations of its own
    (``n_islands = K * R`` islands; island ``j`` holds hypothesis ``j // R`` only), so that no
    hypothesis can lose the states that explain it to another's resampling; ``se`` is then the
    jackknife over the ``R`` independent replicates (see :func:`_summarise`)."""
    from tqdm.auto import tqdm

    state: dict = {}
    tr = _trace(lambda: model.init(state, 1), -2)
    site = tr.nodes[model.hypothesis_site]
    prior = site["fn"].log_prob(site["value"]).reshape(-1).double()
    state, inc, _ = _flatten(model, state, _site_logs(tr, skip=model.hypothesis_site), 1)
    m = model.state_event_dims
    K = _n_hyp(model)
    # per-hypothesis populations start as one exact population holding every hypothesis's weight;
    # they split (see _split) at the first random approximation, so while the states fit the
    # answer is exact and computed once, not once per replicate
    split = replicates is None
    if replicates is not None:
        n_islands, budget = 1, per_island * K * replicates
    state = {k: (v.expand((n_islands,) + v.shape[1:]).clone() if k in m else v) for k, v in state.items()}
    W = (prior[None, :] + inc - math.log(n_islands)).expand(n_islands, K).clone()
    pts = _Particles(model, state, W, torch.arange(n_islands))

    def split_now(pts):
        nonlocal split, n_islands
        split, n_islands = True, K * replicates
        out = _split(pts, model, K, replicates)
        return out.prune(per_island, gen, n_islands, strata_share=strata_share)[0]

    rec = {k: [] for k in RECORD_KEYS}
    draws = {"intention": []}
    n_draws = engine.draws
    draw_gen = gen if draw_gen is None else draw_gen
    partial = None if site_values is None else _PartialExpand(site_values, -3, gen)
    lost = False  # some hypothesis of positive probability was dropped (SIS only)
    lineage = None if exact or n_islands > 1 or replicates is not None else _Lineage()
    prev_groups: list = []  # groups of exchangeable fruits whose cells the states keep sorted
    for t in tqdm(range(model.n_steps), desc=f"{model.name} ({engine.name}{desc})", unit="step",
                  disable=not progress, leave=False):
        resampled = part_used = False
        groups = _groups(model, t)
        if groups != prev_groups:
            pts = pts.unlump(prev_groups, groups)
        subs = model.substeps(t)
        for i, sub in enumerate(subs):
            active = sub.active(pts.state)
            n_act = len(pts) if active is None else int(active.sum())
            part = None
            if not split and partial is not None and len(pts) + n_act * (sub.branching - 1) > expand_budget:
                pts = split_now(pts)  # a partial expansion is random: the replicates start here
                resampled = True
                active = sub.active(pts.state)
                n_act = len(pts) if active is None else int(active.sum())
            if partial is not None and len(pts) + n_act * (sub.branching - 1) > expand_budget:
                # the full expansion does not fit: expand each state into as many values as fit
                part = partial
                part.values = max(site_values, expand_budget // max(n_act, 1))
            part_used = part_used or (part is not None and part.values < sub.branching)
            lost = lost or part_used
            width = sub.branching if part is None else min(sub.branching, part.values)
            n_new = len(pts) + n_act * (width - 1)
            if n_new > max_expand and not split:
                pts, resampled = split_now(pts), True
                n_act = len(pts) if sub.active(pts.state) is None else int(sub.active(pts.state).sum())
                n_new = len(pts) + n_act * (width - 1)
            if n_new > max_expand:
                # memory guard: never hold more than max_expand successors at once
                if exact:
                    raise InferenceError("max_states", engine.max_states,
                                         f"exact enumeration needs {len(pts):,} states times up to {sub.branching} values of "
                                         f"{sub.name} ({n_new:,} successors, more than {max_expand:,}) at step {t}; "
                                         "use the SIS engine, a smaller world, or raise max_states")
                target = max(1, max_expand // (width * n_islands))
                pts, pruned = pts.prune(target, gen, n_islands, lineage, defensive, strata_share)
                resampled = resampled or pruned
                lost = lost or pruned
            pts = pts.apply(sub, part, lineage)
            if sub.branching > 1:
                # equal states from one site's values are merged with the next site's (when it
                # expands too and the successors fit); after the step's last site, the cells of
                # exchangeable fruits are sorted first (sorted earlier, a fruit could be offered
                # a second chance to be noticed within the step)
                last = not any(s.branching > 1 for s in subs[i + 1:])
                if last or not (subs[i + 1].branching > 1 and n_new <= max_candidates):
                    pts = pts.sort_groups(groups) if last else pts.merge()
            _check_alive(pts, model, t, lost)
            if not exact and len(pts) > max_candidates:
                # within a step, keep at most max_candidates successors (the heaviest, and an
                # unbiased resample of the rest) before the action weighs them
                if not split:
                    pts, resampled = split_now(pts), True
                pts, pruned = pts.prune(max(1, max_candidates // n_islands), gen, n_islands, lineage, defensive,
                                         strata_share)
                resampled = resampled or pruned
                lost = lost or pruned
            if exact and len(pts) > engine.max_states:
                raise InferenceError("max_states", engine.max_states,
                                     f"exact enumeration needs {len(pts):,} states at step {t} (after {sub.name}); "
                                     "use the SIS engine, a smaller world, or raise max_states")
        prev_groups = groups
        if exact and len(pts) > engine.max_states:
            raise InferenceError("max_states", engine.max_states,
                                 f"exact enumeration needs {len(pts):,} states at step {t}; "
                                 "use the SIS engine, a smaller world, or raise max_states")
        _check_alive(pts, model, t, lost)
        lz = _summarise(model, pts, t, rec, draws, draw_gen, n_draws, n_islands, exact or not split, lineage, groups,
                        replicates if split and replicates is not None else None, torch.isfinite(prior))
        if not split:  # still one exact population: every replicate would agree
            rec["islands_eff"][-1] = float(replicates)
        rec["log_evidence"].append(float(lz))
        if not split and len(pts) > budget:
            pts, resampled = split_now(pts), True
        elif per_island is not None and split:
            pts, pruned = pts.prune(per_island, gen, n_islands, lineage, defensive, strata_share)
            resampled = resampled or pruned
        rec["resampled"].append(resampled)
        lost = lost or resampled
    if exact:
        rec["ess"] = [float("nan")] * len(rec["ess"])
    return rec, draws


@dataclass
class Enumeration:
    """Exact inference: every discrete latent expanded, equal states merged, nothing dropped.

    ``max_states`` guards against state spaces too big to hold (use :class:`SIS` there): the
    engine stops with an :class:`InferenceError` giving the state count before it allocates more
    than ``max_states`` states, or ``candidate_factor * max_states`` successors within a step.
    ``draws`` equal-weight samples per step are kept for ArviZ (seeded by ``seed``).
    """

    max_states: int = 1_000_000
    draws: int = 200
    seed: int = 0
    candidate_factor: int = 8

    name = "enumerate"

    def run(self, model, progress: bool = False) -> Posterior:
        check_model(model)
        eng = self.checked()
        rec, draws = _one_thread(lambda: _forward(
            eng, model, progress, exact=True, n_islands=1, per_island=None, max_candidates=eng.max_states,
            max_expand=eng.max_states * eng.candidate_factor, gen=_stream(eng.seed, 0, 0),
            draw_gen=_stream(eng.seed, 1, 0)))
        rec["unresolved"] = [False] * len(rec["se"])
        return _result(model, eng, rec, draws)

    def checked(self) -> "Enumeration":
        """This engine with its settings checked, as plain ints (numpy integers are accepted)."""
        return replace(self, max_states=whole("max_states", self.max_states, "a whole number >= 1 of states", lo=1),
                       draws=_draws(self.draws), seed=_seed(self.seed),
                       candidate_factor=whole("candidate_factor", self.candidate_factor, "a whole number >= 1 "
                                              "(successors allowed within a step, in units of max_states)", lo=1))


@dataclass
class SIS:
    """Sequential importance sampling with a fully adapted proposal, optimal resampling, one
    population per hypothesis and effort that adapts to a target error.

    At every step each particle is expanded into its successors (the values of the step's
    discrete sites), weighted by the observed action, merged with equal states, and, when a
    population holds more than its share of ``particles``, resampled down by Fearnhead-Clifford
    resampling. When the states never outgrow the particles the answer is exact (``se`` is 0).

    **Populations** (``populations="hypothesis"``, the default). The intention (with a rationality
    grid, intention x rationality) is a static discrete hypothesis, so its posterior is a ratio
    of evidences ``prior_h Z_h / sum``. Every hypothesis gets ``replicates`` independent
    populations of its own (``particles // (hypotheses * replicates)`` states each), tracking the
    beliefs that explain the actions *under that hypothesis*: no hypothesis can lose its
    explanations to another's resampling. The pooled answer sums the populations' weights; its
    standard error ``se`` is the delete-one jackknife over the replicates (see
    :func:`_jackknife`; with a rationality grid the largest over P(apple) and each
    P(rationality)), which cannot vanish while the replicates disagree.

    **Effort** (``target_error``, ``max_particles``). A step whose ``se`` exceeds ``target_error``
    makes the engine run again from step 0 with more particles (a fresh random stream): the power of
    two, at least 2, that ``se ~ 1 / sqrt(particles)`` says should reach the target there; and
    the answers from that step on come from the larger run; this repeats while the budget
    ``max_particles`` (default 16,000, or ``particles`` if more) allows. The choice at step ``t`` reads steps up to ``t`` only, so the answers
    stay causal (a prefix of the episode gets the same bits). Steps still above the target are
    marked ``unresolved`` (:attr:`Posterior.unresolved`); ``target_error=None`` runs once.

    **Strata** (``strata_share``, default 0.5 with per-hypothesis populations). When a population
    is resampled, that share of its selection mass is spread equally over the model's strata (the
    kinds of explanation: which fruits the belief holds, :meth:`TheoryOfMindModel.strata`), the
    rest in proportion to the weights; the survivors are reweighted by the inverse of their
    selection probability, so the answer stays unbiased. An explanation that is unlikely when it
    arises (the actor has missed a fruit it could see: a factor ``1 - p_detect`` at every step it
    stays missed) keeps representatives until the later actions (the actor ignores that fruit)
    decide it; with the weights alone it was resampled away first, and every replicate missed it
    alike, so that they agreed on a wrong answer.

    ``populations="shared"`` is the earlier scheme: one population carrying every hypothesis's
    weight (``islands=k``: k independent ones), with the genealogy estimate of ``se`` (see
    :class:`_Lineage`) and ``resample="defensive"`` (states kept by the mean of the hypotheses'
    own posteriors) or ``"posterior"``. It can be confidently wrong when every state that
    explains a later action was resampled away; it is kept for comparison.

    A site is expanded into all its values when the successors fit in ``expand_factor *
    max_candidates``; otherwise each state is expanded into ``max(site_values, expand_factor *
    max_candidates // states)`` of its values, chosen by Fearnhead-Clifford resampling of the
    site's distribution (the heavy values, e.g. "not noticed", exactly; the others by chance,
    weighted as importance samples; see :class:`_PartialExpand`). ``max_candidates`` (default 2
    per particle with per-hypothesis populations, 16 with a shared one) bounds the successors that the action weighs within one step. ``seed`` fixes
    every random draw; ``draws`` equal-weight samples per step are kept for ArviZ, from a random
    stream of their own (the posterior does not depend on ``draws``).
    """

    particles: int = 1000
    islands: int = 1
    seed: int = 0
    draws: int = 200
    max_candidates: int | None = None
    site_values: int = 4
    expand_factor: int = 4
    resample: str = "defensive"
    populations: str = "hypothesis"
    replicates: int = 8
    target_error: float | None = 0.02
    max_particles: int | None = None
    strata_share: float | None = None

    name = "sis"

    def run(self, model, progress: bool = False) -> Posterior:
        check_model(model)
        eng = self.checked()
        if eng.populations == "shared":
            rec, draws = _one_thread(lambda: self._pass(eng, model, progress, eng.particles, 0))
            T = len(rec["se"])
            rec["particles"] = [eng.particles] * T
            rec["unresolved"] = [False] * T
            return _result(model, eng, rec, draws)
        out = draws = None
        n, level, t0 = eng.particles, 0, 0
        while True:
            r, d = _one_thread(lambda: self._pass(eng, model, progress, n, level))
            T = len(r["se"])
            r["particles"] = [n] * T
            if out is None:
                out, draws = r, d
            else:  # the answers from step t0 on come from the larger run
                for k, v in r.items():
                    out[k][t0:] = v[t0:]
                for k, v in d.items():
                    draws[k][t0:] = v[t0:]
            if eng.target_error is None:
                break
            bad = [t for t in range(t0, T) if not out["se"][t] <= eng.target_error]
            if not bad or n >= eng.max_particles:
                break
            # an error falls as 1 / sqrt(particles): grow by the power of two that should bring the
            # first unresolved step under the target (at least 2, at most to the budget)
            ratio = (min(out["se"][bad[0]], 0.5) / eng.target_error) ** 2
            grow = 2 ** max(1, math.ceil(math.log2(ratio))) if math.isfinite(ratio) else 2
            t0, n, level = bad[0], min(n * grow, eng.max_particles), level + 1
        tgt = eng.target_error
        out["unresolved"] = [tgt is not None and not se <= tgt for se in out["se"]]
        return _result(model, eng, out, draws)

    @staticmethod
    def _pass(eng, model, progress, n, level):
        split = eng.populations == "hypothesis"
        cap = eng.max_candidates if eng.max_candidates is not None else (2 if split else 16) * n
        cap = max(cap, n)
        n_isl = _n_hyp(model) * eng.replicates if split else eng.islands
        return _forward(eng, model, progress, exact=False, n_islands=n_isl,
                        per_island=max(1, n // n_isl), max_candidates=cap, max_expand=max(16 * cap, 1 << 20),
                        # level 0 resamples from the seed's own generator (the earlier scheme's bits are
                        # unchanged); every larger level has a stream of its own
                        gen=torch.Generator().manual_seed(eng.seed) if level == 0 else _stream(eng.seed, 0, level),
                        site_values=eng.site_values,
                        expand_budget=eng.expand_factor * cap, defensive=eng.resample == "defensive",
                        replicates=eng.replicates if split else None, draw_gen=_stream(eng.seed, 1, level),
                        desc=f", {n:,} particles" if level else "", strata_share=eng.strata_share)

    def checked(self) -> "SIS":
        """This engine with its settings checked, as plain ints (numpy integers are accepted)."""
        n = whole("particles", self.particles, "a whole number of particles >= 1", lo=1)
        islands = whole("islands", self.islands, f"a whole number of islands in 1..particles ({n}) "
                        "(1: one population, the default)", lo=1, hi=n)
        cap = None if self.max_candidates is None else \
            whole("max_candidates", self.max_candidates, f"a whole number >= particles ({n}), or None", lo=n)
        site_values = whole("site_values", self.site_values, "a whole number >= 2 of values to expand each site into",
                            lo=2)
        expand = whole("expand_factor", self.expand_factor, "a whole number >= 0 (a site is expanded into all its "
                       "values while the successors fit in expand_factor * max_candidates)", lo=0)
        if self.resample not in ("posterior", "defensive"):
            raise InputError("resample", self.resample, "'defensive' (keep states by the mean of the intentions' own "
                             "posteriors, the default) or 'posterior' (by their posterior weight)")
        if self.populations not in ("hypothesis", "shared"):
            raise InputError("populations", self.populations, "'hypothesis' (independent populations per hypothesis, "
                             "the default) or 'shared' (one population for every hypothesis, the earlier scheme)")
        if islands > 1 and self.populations == "hypothesis":
            raise InputError("islands", islands, "islands split a shared population (populations='shared'); "
                             "per-hypothesis populations are replicated by `replicates` instead")
        reps = whole("replicates", self.replicates, "a whole number >= 2 of independent populations per hypothesis "
                     "(the standard error is their jackknife)", lo=2)
        tgt = self.target_error
        if tgt is not None:
            ok = isinstance(tgt, (int, float)) and not isinstance(tgt, bool) and math.isfinite(float(tgt)) \
                and 0 < float(tgt) <= 0.5
            if not ok:
                raise InputError("target_error", tgt, "a standard error in (0, 0.5] that every step should reach, "
                                 "or None (run once at `particles`)")
            tgt = float(tgt)
        maxp = max(n, 16000) if self.max_particles is None else \
            whole("max_particles", self.max_particles, f"a whole number >= particles ({n}) of particles that "
                  "the effort may grow to, or None (16000, or `particles` if more)", lo=n)
        share = self.strata_share
        if share is None:
            share = 0.5 if self.populations == "hypothesis" else 0.0
        else:
            ok = isinstance(share, (int, float)) and not isinstance(share, bool) and 0.0 <= float(share) <= 1.0
            if not ok:
                raise InputError("strata_share", share, "a share in [0, 1] of the resampling mass spread over the "
                                 "model's strata (kinds of explanation), or None (0.5 with per-hypothesis "
                                 "populations, 0 with a shared one)")
            share = float(share)
        return replace(self, particles=n, islands=islands, seed=_seed(self.seed), draws=_draws(self.draws),
                       max_candidates=cap, site_values=site_values, expand_factor=expand, replicates=reps,
                       target_error=tgt, max_particles=maxp, strata_share=share)


def _result(model, engine, rec: dict, draws: dict):
    """The model's own result from the engine's records (``model.posterior``), or the fruit
    field's :class:`Posterior`."""
    build = getattr(model, "posterior", None)
    return build(engine, rec, draws) if build is not None else Posterior.from_records(model, engine, rec, draws)


def _seed(seed) -> int:
    return whole("seed", seed, f"a whole number in 0..{SEED_MAX} (2**64 - 1, what torch.Generator takes)", lo=0,
                 hi=SEED_MAX)


def _draws(draws) -> int:
    return whole("draws", draws, "a whole number >= 0 of equal-weight samples kept per step (0: none)", lo=0)
