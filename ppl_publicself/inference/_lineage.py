"""The genealogy of one SIS run (the shared population's single-run standard error)."""

from __future__ import annotations

import math

import torch

from ._hypotheses import _lse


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
