"""Pearson r, its bootstrap interval over participants, and the people's split-half reliability."""

from __future__ import annotations

from typing import Any

import numpy as np

from ...stats import pearson

__all__ = ["pearson", "participant_sums", "r_of_sums", "bootstrap_counts", "bootstrap_r", "split_half"]


def participant_sums(x, y, pid, n_p) -> np.ndarray:
    """Per participant: count, sum x, sum y, sum x^2, sum y^2, sum xy (of x, y centred on their means)."""
    dx, dy = x - x.mean(), y - y.mean()
    return np.stack([np.bincount(pid, weights=w, minlength=n_p)
                     for w in (np.ones_like(dx), dx, dy, dx * dx, dy * dy, dx * dy)], axis=1)


def r_of_sums(S: np.ndarray) -> np.ndarray:
    n, sx, sy, sxx, syy, sxy = np.moveaxis(S, -1, 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        vx, vy = sxx - sx * sx / n, syy - sy * sy / n
        r = (sxy - sx * sy / n) / np.sqrt(vx * vy)
    bad = ~(n >= 2) | ~(vx > 1e-24 * np.maximum(n, 1)) | ~(vy > 1e-24 * np.maximum(n, 1))
    return np.where(bad, np.nan, np.clip(r, -1.0, 1.0))


def bootstrap_counts(n_participants: int, resamples: int, seed: int) -> np.ndarray:
    """``resamples`` x ``n_participants`` counts: how often each participant is drawn in each
    resample of the participants with replacement (one seeded generator)."""
    rng = np.random.default_rng(seed)
    return rng.multinomial(n_participants, np.full(n_participants, 1.0 / n_participants), size=resamples)


def bootstrap_r(x, y, pid, counts: np.ndarray, level: float = 0.95) -> tuple[float, float]:
    """Percentile bootstrap interval of Pearson r over participants: ``pid[i]`` is the index of the
    participant of point ``i``; ``counts`` from :func:`bootstrap_counts`. NaN when fewer than half
    the resamples give a defined r."""
    x, y, pid = np.asarray(x, float), np.asarray(y, float), np.asarray(pid, int)
    if len(x) < 2:
        return float("nan"), float("nan")
    S = participant_sums(x, y, pid, counts.shape[1])
    rs = r_of_sums(counts @ S)
    ok = rs[np.isfinite(rs)]
    if len(ok) < 0.5 * len(rs):
        return float("nan"), float("nan")
    a = (1 - level) / 2
    lo, hi = np.quantile(ok, [a, 1 - a])
    return float(lo), float(hi)


def split_half(values: np.ndarray, *, splits: int = 200, seed: int = 0) -> dict[str, Any]:
    """Split-half reliability of the people's mean curve: ``values`` is participants x cells
    (episode-steps; NaN where a participant did not answer). Each of ``splits`` random halves of
    the participants (seeded) gives the Pearson r between the two halves' mean answers over the
    cells both halves answered, corrected by Spearman-Brown (``2 r / (1 + r)``) to the full
    group. Returns the mean corrected value (``reliability``), its 2.5 and 97.5 percentiles over
    the splits, and the uncorrected mean ``r_half``; NaN with fewer than two participants."""
    values = np.asarray(values, dtype=float)
    n = values.shape[0]
    nan = {"reliability": float("nan"), "low": float("nan"), "high": float("nan"), "r_half": float("nan"),
           "splits": 0, "participants": int(n)}
    if n < 2:
        return nan
    rng = np.random.default_rng(seed)
    rs = []
    for _ in range(splits):
        perm = rng.permutation(n)
        a, b = values[perm[: n // 2]], values[perm[n // 2:]]
        with np.errstate(invalid="ignore"), _quiet():
            ma, mb = np.nanmean(a, 0), np.nanmean(b, 0)
        ok = np.isfinite(ma) & np.isfinite(mb)
        rs.append(pearson(ma[ok], mb[ok]))
    rs = np.array(rs)
    rs = rs[np.isfinite(rs)]
    if not len(rs):
        return nan
    sb = 2 * rs / (1 + rs)
    return {"reliability": float(sb.mean()), "low": float(np.quantile(sb, 0.025)), "high": float(np.quantile(sb, 0.975)),
            "r_half": float(rs.mean()), "splits": int(len(rs)), "participants": int(n)}


class _quiet:
    """Silence numpy's 'mean of empty slice' warning (a cell no one in a half answered)."""

    def __enter__(self):
        import warnings

        self._w = warnings.catch_warnings()
        self._w.__enter__()
        warnings.simplefilter("ignore", RuntimeWarning)

    def __exit__(self, *exc):
        return self._w.__exit__(*exc)
