"""The model's enumerated hypotheses and the answers they give (the intention, for the fruit
field): how many, which answer each gives, and log-weights summed per answer."""

from __future__ import annotations

import torch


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
    """log of each row's total weight (``logaddexp`` of the two columns, as before there were more):
    the shared population's lineage keeps these bits; the engines' other row totals are
    :func:`_row_lse`'s (``logsumexp``'s bits)."""
    return torch.logaddexp(W[:, 0], W[:, 1]) if W.shape[1] == 2 else torch.logsumexp(W, 1)


def _row_lse(W: torch.Tensor) -> torch.Tensor:
    """(N,) log of each row's total weight, ``logsumexp(W, 1)``. Where no row holds more than one
    finite weight (per-hypothesis populations, once split) that is the row's largest, to the bit
    (``log(exp(0) + exp(-inf)) = 0``), and the exponentials are skipped."""
    if W.shape[1] == 1:
        return W[:, 0]
    if W.shape[0] == 0:
        return torch.logsumexp(W, 1)
    if int(torch.isfinite(W[0]).sum()) <= 1 and bool((torch.isfinite(W).sum(1) <= 1).all()):
        return W.amax(1)
    return torch.logsumexp(W, 1)
