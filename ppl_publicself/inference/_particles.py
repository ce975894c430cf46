"""Weighted particle states: expansion by a model's piece, merging of equal states, the lumping
of exchangeable groups, and Fearnhead-Clifford resampling (with strata)."""

from __future__ import annotations

import math

import torch

from ._expand import _flatten, _site_logs, _trace
from ._lineage import _Lineage
from ._resampling import _lead_margin, _select, _selection_measure


def _group(island: torch.Tensor, parts: list, radix: int | None):
    """Group rows with equal (island, state): the group index of every row (groups sorted by key)
    and the number of groups. Small integer states are packed into one int64 key (fast)."""
    cols = (parts[0] if len(parts) == 1 else torch.cat(parts, 1)) if parts else \
        torch.zeros(len(island), 0, dtype=torch.long)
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
        """The particles at the (N',) long indices ``idx``, in that order (``index_select``: the
        same values as ``x[idx]``, a few times faster on CPU)."""
        m = self.model.state_event_dims
        state = {k: (v.index_select(0, idx) if k in m else v) for k, v in self.state.items()}
        return _Particles(self.model, state, self.W.index_select(0, idx), self.island.index_select(0, idx),
                          self.anc.index_select(0, idx), self.frac.index_select(0, idx))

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
        uniq_state = dict(part.state) if rep is None else \
            {k: (v.index_select(0, rep) if k in m else v) for k, v in part.state.items()}
        sub_state = dict(uniq_state)
        tr = _trace(lambda: sub.fn(sub_state), -3, partial)
        new, inc, parent = _flatten(self.model, sub_state, _site_logs(tr, partial and partial.corrections,
                                                                     self.model.hypothesis_site), U)
        if rep is not None:
            # successors of distinct state u, handed to every particle whose state is u
            order = torch.argsort(parent, stable=True)
            cnt = torch.bincount(parent, minlength=U)
            start = torch.cumsum(cnt, 0) - cnt
            n_succ = cnt.index_select(0, u_of)
            p_rep = torch.repeat_interleave(torch.arange(len(part)), n_succ)
            offs = torch.arange(len(p_rep)) - (torch.cumsum(n_succ, 0) - n_succ).index_select(0, p_rep)
            j = order.index_select(0, start.index_select(0, u_of.index_select(0, p_rep)) + offs)
            new = {k: (v.index_select(0, j) if k in m else v) for k, v in new.items()}
            inc, parent = inc.index_select(0, j), p_rep
        out = _Particles(self.model, new, part.W.index_select(0, parent) + inc, part.island.index_select(0, parent),
                         part.anc.index_select(0, parent), part.frac.index_select(0, parent))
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
            if len(idx) == 2:  # a pair (the fruit field's groups): its sort is a min and a max
                a, b = cell[:, idx[0]], cell[:, idx[1]]
                cell[:, idx[0]], cell[:, idx[1]] = torch.minimum(a, b), torch.maximum(a, b)
            else:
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
        s = torch.zeros((U, K), dtype=W.dtype).index_add(0, inv, torch.exp(W - safe_m.index_select(0, inv)))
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
        p = _selection_measure(self, n_islands, defensive, strata_share)
        order, keep, chosen, k_g, ps, o2 = _select(p, self.island, counts, per_island, u_isl,
                                                   _lead_margin(self.model, self.W))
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
