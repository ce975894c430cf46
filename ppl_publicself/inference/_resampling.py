"""Fearnhead and Clifford's (2003) optimal resampling, written once (:func:`_fc_threshold`) and
used twice: to expand a large site into some of its values (:func:`_fc_values`) and to bring a
population down to its budget (:func:`_select`, with the selection measure of
:func:`_selection_measure`: weights, defensive mixtures, strata)."""

from __future__ import annotations

import math

import torch

from ._hypotheses import _by_group, _row_lse


def _fc_threshold(ps, tail, rank, group, n_groups: int, M: int, eligible):
    """Fearnhead and Clifford's threshold in every group of weights (a row of a site's values, or
    an island's states): ``kappa`` solves ``sum_i min(1, p_i / kappa) = M``. Given each group's
    weights ``ps`` heaviest first (``rank`` 0, 1, ...), ``tail`` the mass of this and the lighter
    ones, it is ``tail_r / (M - r)`` at the first rank ``r`` (of the ``eligible`` weights) with
    ``p_r`` below that; the weights before it are kept for sure. Returns ``first`` (n_groups,),
    ``M`` where every weight is kept for sure, and ``kappa`` (n_groups,)."""
    kap_r = tail / (M - rank).clamp(min=1).to(ps.dtype)
    ok = eligible & (rank < M) & (ps < kap_r)
    first = torch.full((n_groups,), M, dtype=torch.long).scatter_reduce(
        0, group, torch.where(ok, rank, torch.full_like(rank, M)), "amin")
    at = first.clamp(max=M - 1)
    kap = torch.zeros(n_groups, dtype=ps.dtype).scatter_reduce(
        0, group, torch.where(rank == at.index_select(0, group), kap_r, torch.zeros_like(kap_r)), "amax")
    return first, kap


def _fc_values(probs: torch.Tensor, M: int, gen: torch.Generator):
    """Fearnhead-Clifford choice of ``M`` values in every row of ``probs`` (N, K): the values
    ``(M, N)`` in increasing order and their log-weight corrections ``(M, N)`` (see
    :class:`~ppl_publicself.inference._expand._PartialExpand`). Where every row is the same
    distribution (a notice site: every state expanded has the fruit still unknown), the threshold
    and the strata are computed on one row and only the draws on all: the same bits (every step
    but the draw is row by row), for a fraction of the work."""
    N = probs.shape[0]
    if N > 1 and (probs.stride(0) == 0 or bool((probs == probs[:1]).all())):
        probs = probs[:1]
    q = probs / probs.sum(-1, keepdim=True)
    n, K = q.shape
    top, top_i = torch.topk(q, M, dim=-1)  # (n, M), heaviest first
    r = torch.arange(M)
    tail = (1.0 - (torch.cumsum(top, -1) - top)).clamp(min=0.0)  # mass of the r-th heaviest and lighter
    first, kap = _fc_threshold(top.reshape(-1), tail.reshape(-1), r.repeat(n), torch.arange(n).repeat_interleave(M),
                               n, M, (top > 0).reshape(-1))
    sure = torch.zeros(n, K, dtype=torch.bool)
    sure.scatter_(-1, top_i, r[None, :] < first[:, None])
    sure &= q > 0
    light = ~sure & (q > 0)
    k_s = torch.where(first < M, kap, torch.ones_like(kap))
    lq = torch.where(light, q, torch.zeros_like(q)) / k_s[:, None]
    cs = torch.cumsum(lq, -1)
    u = torch.rand(N, 1, generator=gen, dtype=q.dtype)
    chosen = light & (torch.floor(cs - u) > torch.floor(cs - lq - u))
    keep = sure | chosen
    # the kept values of every row first, in increasing order (the M smallest of distinct keys by
    # topk: the indices a stable sort of ~keep gives, faster); a row with fewer than M keeps fills
    # its slots with weight zero
    key = (~keep).to(torch.int32) * K + torch.arange(K, dtype=torch.int32)
    order = torch.topk(key, M, dim=-1, largest=False, sorted=True).indices
    kept = keep.gather(-1, order)
    qv = q.expand(N, K).gather(-1, order)
    corr = torch.where(chosen.gather(-1, order), torch.log(k_s)[:, None] - torch.log(qv), torch.zeros_like(qv))
    corr = torch.where(kept, corr, torch.full_like(corr, -math.inf))
    return order.T.contiguous(), corr.T.contiguous()


def _selection_measure(pts, n_islands: int, defensive: bool, strata_share: float) -> torch.Tensor:
    """(N,) each state's share of its island in the resampling: its normalised weight, or with
    ``defensive`` the mean of the hypotheses' own posteriors over the island's states; with
    ``strata_share`` that share of the mass spread equally over the strata (:func:`_by_stratum`)."""
    wp = _row_lse(pts.W)
    isl = pts.island
    zmax = torch.full((n_islands,), -math.inf, dtype=wp.dtype).scatter_reduce(0, isl, wp, "amax")
    e = torch.exp(wp - zmax.index_select(0, isl))
    tot = torch.zeros(n_islands, dtype=wp.dtype).index_add(0, isl, e)
    if not defensive:
        p = e / tot.index_select(0, isl)
    else:
        K = pts.W.shape[1]
        zc = torch.full((n_islands, K), -math.inf, dtype=wp.dtype).scatter_reduce(
            0, isl[:, None].expand(-1, K), pts.W, "amax")
        zc = torch.where(torch.isfinite(zc), zc, torch.zeros_like(zc))
        ec = torch.exp(pts.W - zc.index_select(0, isl))
        tc = torch.zeros(n_islands, K, dtype=wp.dtype).index_add(0, isl, ec)
        pc = ec / torch.where(tc > 0, tc, torch.ones_like(tc)).index_select(0, isl)
        p = pc.sum(1) / (tc > 0).sum(1).clamp(min=1).index_select(0, isl).to(pc.dtype)
    if strata_share > 0.0:
        p = (1.0 - strata_share) * p + strata_share * _by_stratum(pts.model, pts.state, p, isl, n_islands)
    return p


def _select(p: torch.Tensor, isl: torch.Tensor, counts: torch.Tensor, M: int, u_isl: torch.Tensor,
            margin: torch.Tensor):
    """Fearnhead-Clifford resampling of every island (states ``isl``, selection measure ``p``)
    down to ``M`` states: the states heavier than the island's ``kappa`` are kept, the others by
    systematic sampling (one uniform ``u_isl`` per island) in order of ``margin`` (each state's
    log-odds of the leading answer, :func:`_lead_margin`), so the survivors are stratified over
    it. Returns the kept states' indices in the order ``p`` was sorted (``order[keep]``), which of
    them were kept by chance, their ``kappa``, the weights ``p`` sorted, and the systematic order."""
    return _draw(_prepare(p, isl, counts, M, margin), u_isl)


def _argsort_key(key: torch.Tensor) -> torch.Tensor:
    """``torch.argsort(key, stable=True)`` of a float64 ``key`` that is never negative: the same
    permutation, sorted as the keys' bit patterns read as int64 (for non-negative doubles their
    order is the numbers' order, and equal numbers have equal patterns), which torch sorts by
    radix, several times faster on many states. A key with a negative or NaN entry is sorted as is."""
    if len(key) and bool((key >= 0).all()):
        return torch.argsort((key + 0.0).view(torch.int64), stable=True)  # + 0.0: a -0.0 becomes +0.0
    return torch.argsort(key, stable=True)


def _prepare(p, isl, counts, M: int, margin):
    """What :func:`_select` computes from the weights alone (the sorts and every island's
    ``kappa``), so that several uniforms can draw from one island (:func:`_draw`)."""
    n_islands = len(counts)
    order = _argsort_key(isl.double() * 4.0 + (1.0 - p))  # by island, heaviest first
    ps, gi = p.index_select(0, order), isl.index_select(0, order)
    start = torch.cumsum(counts, 0) - counts
    rank = torch.arange(len(ps)) - start.index_select(0, gi)
    zero = torch.zeros(n_islands, dtype=p.dtype)
    csum = torch.cumsum(ps, 0)
    base = torch.where(start > 0, csum.index_select(0, (start - 1).clamp(min=0)), zero)
    tail = 1.0 - ((csum - base.index_select(0, gi)) - ps)  # sum of this and lighter states of the island
    big = counts.index_select(0, gi) > M
    first, kap = _fc_threshold(ps, tail, rank, gi, n_islands, M, big)
    sure = ~big | (rank < first.clamp(max=M - 1).index_select(0, gi))
    # systematic selection among the lighter states (strata of width kappa, offset u kappa). The
    # order runs from the less to the more likely answer overall (so that swapping the answers'
    # roles gives the same selection, bit for bit)
    light = ~sure
    pa = torch.sigmoid(margin).nan_to_num(0.5).index_select(0, order)
    o2 = _argsort_key(gi.double() * 4.0 + torch.where(light, 1.0 + pa, torch.zeros_like(pa)))
    cs = torch.cumsum(torch.where(light, ps, torch.zeros_like(ps)).index_select(0, o2), 0)
    base = torch.where(start > 0, cs.index_select(0, (start - 1).clamp(min=0)), zero)
    rest_cum = torch.empty_like(cs).index_copy_(0, o2, cs - base.index_select(0, gi.index_select(0, o2)))
    kap_g = kap.index_select(0, gi)
    k_g = torch.where(kap_g > 0, kap_g, torch.ones_like(ps))
    return order, sure, light, rest_cum, k_g, ps, gi, o2


def _draw(prep, u_isl: torch.Tensor):
    """The systematic draw of :func:`_select` with one uniform per island (``u_isl``)."""
    order, sure, light, rest_cum, k_g, ps, gi, o2 = prep
    u = u_isl.index_select(0, gi)
    chosen = light & (torch.floor(rest_cum / k_g - u) > torch.floor((rest_cum - ps) / k_g - u))
    return order, sure | chosen, chosen, k_g, ps, o2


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
    key = isl.long() * span + lab  # one int64 key per (island, stratum)
    if n_islands * span <= 1 << 20:
        # few strata: a dense table of every (island, stratum), summed in the rows' order as below
        mass = torch.zeros(n_islands * span, dtype=p.dtype).index_add(0, key, p)
        m = mass.index_select(0, key)
        live = (mass.reshape(n_islands, span) > 0).sum(1).to(p.dtype)
    else:
        key, kinv = torch.unique(key, return_inverse=True)
        mass = torch.zeros(len(key), dtype=p.dtype).index_add(0, kinv, p)
        m = mass.index_select(0, kinv)
        live = torch.zeros(n_islands, dtype=p.dtype).index_add(0, key // span, (mass > 0).to(p.dtype))
    share = torch.where(m > 0, p / torch.where(m > 0, m, torch.ones_like(m)), torch.zeros_like(p))
    # a stratum with no mass at all (every state dead) gets none: the others share the island's
    return share / live.clamp(min=1.0).index_select(0, isl)
