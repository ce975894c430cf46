"""One posterior from independent runs: the answer they share, an error that covers their spread,
and a flag wherever they disagree beyond their own errors.

A sampled answer's standard error comes from within its run (the replicates' jackknife). Two
failures no such error can show are caught by comparing runs with different seeds: one run
answering from a smaller effort level than another's exact one, and runs whose replicates each
agree on a different side. :func:`pool` reads the runs of :func:`~ppl_publicself.inference.infer_chains`
(or any runs of one model on one episode) and gives a :class:`Posterior` whose

* answer is the runs' mean (each run an estimate of the same posterior);
* ``se`` is the larger of the error the runs report for that mean, ``sqrt(sum se_i^2) / R``, and
  the spread between them, ``sd(p_i) / sqrt(R)``: it cannot vanish while the runs disagree;
* ``unresolved`` marks every step some run leaves unresolved and every step where two runs lie
  further apart than ``z sqrt(se_i^2 + se_j^2) + slack`` (by default the band of
  ``benchmarks/sweep.py``): runs that agree within their errors are not flagged for that, runs
  that do not are, whatever they report.

With a rationality grid, the spread and the disagreement are read on P(apple) and on each
P(rationality), as the engines' ``se`` is. Nothing here runs inference.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..errors import InputError
from .results import Posterior

__all__ = ["pool", "pool_answers"]


def pool_answers(p, se, unresolved, *, z: float = 3.0, slack: float = 0.01):
    """The rule of :func:`pool` on arrays: ``p`` (R, T) or (R, T, Q) the runs' answers per step
    (Q quantities, e.g. P(apple) and each P(rationality)), ``se`` (R, T) their standard errors,
    ``unresolved`` (R, T) their flags. Returns ``(mean (T,) or (T, Q), se (T,), unresolved (T,),
    disagree (T,))``, ``disagree`` marking the steps where some pair of runs lies outside
    ``z sqrt(se_i^2 + se_j^2) + slack`` on some quantity. A run's ``se`` that is NaN (none
    reported) counts as 0 in the reported part; the spread still counts."""
    p = np.asarray(p, dtype=float)
    q = p if p.ndim == 3 else p[..., None]
    e = np.nan_to_num(np.asarray(se, dtype=float), nan=0.0)
    u = np.asarray(unresolved, dtype=bool)
    R, T = q.shape[:2]
    if e.shape != (R, T) or u.shape != (R, T):
        raise InputError("se", e.shape, f"one standard error and one flag per run and step: shape {(R, T)}")
    within = np.sqrt((e ** 2).sum(0)) / R
    spread = q.std(0, ddof=1).max(-1) / math.sqrt(R) if R > 1 else np.zeros(T)
    disagree = np.zeros(T, dtype=bool)
    for i in range(R):
        for j in range(i + 1, R):
            width = z * np.sqrt(e[i] ** 2 + e[j] ** 2) + slack
            disagree |= (np.abs(q[i] - q[j]) > width[:, None]).any(-1)
    mean = q.mean(0)
    return (mean if p.ndim == 3 else mean[:, 0]), np.maximum(within, spread), u.any(0) | disagree, disagree


def _same(posts, name, get, what):
    ref = get(posts[0])
    for i, post in enumerate(posts[1:], 1):
        v = get(post)
        equal = (v is None and ref is None) or (v is not None and ref is not None and np.array_equal(np.asarray(v),
                                                                                                   np.asarray(ref)))
        if not equal:
            raise InputError(f"posteriors[{i}].{name}", v if np.ndim(v) == 0 else f"array of shape {np.shape(v)}",
                             f"the same {what} as posteriors[0] ({ref if np.ndim(ref) == 0 else np.shape(ref)}): "
                             "pool runs of one model on one episode (e.g. inference.infer_chains)")


def _mean(posts, name):
    vals = [getattr(p, name) for p in posts]
    return None if any(v is None for v in vals) else np.mean(np.stack(vals), 0)


def pool(posteriors, *, z: float = 3.0, slack: float = 0.01) -> Posterior:
    """One :class:`Posterior` from independent runs of one model on one episode (e.g.
    ``inference.pool(inference.infer_chains(episode, spec, inference.SIS(seed=0), chains=3))``).

    Every per-step probability is the runs' mean; ``se`` and ``unresolved`` follow the rule of
    the module (:func:`pool_answers`): the error covers the runs' spread, and a step where two
    runs disagree beyond ``z`` of their errors plus ``slack`` is unresolved. The effort columns
    add up over the runs (``particles``, ``states``, ``ess``, ``islands_eff``), the log-evidence
    is the log of the runs' mean evidence, the draws are pooled, and ``meta["pooled"]`` records
    the runs' seeds and the steps where they disagree. One run is returned as it is, with that
    record added (an identity)."""
    from .._checks import real

    posts = list(posteriors)
    if not posts:
        raise InputError("posteriors", "[]", "at least one Posterior (the runs to pool)")
    for i, post in enumerate(posts):
        if not isinstance(post, Posterior):
            raise InputError(f"posteriors[{i}]", type(post).__name__, "a Posterior (from inference.infer or "
                             "inference.infer_chains)")
    z = real("z", z, "a finite number >= 0 of standard errors", lo=0.0)
    slack = real("slack", slack, "a finite probability >= 0", lo=0.0)
    for name, what in (("perspective", "perspective"), ("belief", "belief mode"), ("engine", "engine")):
        _same(posts, name, lambda p, name=name: getattr(p, name), what)
    _same(posts, "p_intention.shape", lambda p: p.p_intention.shape, "number of steps and intentions")
    _same(posts, "actions", lambda p: p.actions, "actions (the same episode)")
    _same(posts, "action_observed", lambda p: p.action_observed, "observed steps (the same episode)")
    _same(posts, "fruit_kinds", lambda p: p.fruit_kinds, "fruits (the same episode)")
    _same(posts, "meta['episode']", lambda p: repr(p.meta.get("episode")), "episode")
    seen: dict = {}
    for i, post in enumerate(posts):  # the same run twice would shrink the error it should widen
        settings = post.meta.get("settings")
        if settings:
            key = repr(sorted(settings.items()))
            if key in seen:
                raise InputError(f"posteriors[{i}]", f"the same engine settings as posteriors[{seen[key]}] (seed "
                                 f"{settings.get('seed')})", "independent runs: each with its own seed "
                                 "(inference.infer_chains gives seeds seed, seed + 1, ...)")
            seen[key] = i
    seeds = [(p.meta.get("settings") or {}).get("seed") for p in posts]
    R, T = len(posts), len(posts[0])
    quantities = [np.stack([p.p_apple for p in posts])[..., None]]
    if all(p.p_rationality is not None and p.meta.get("rationality_grid") is not None for p in posts):
        quantities.append(np.stack([p.p_rationality for p in posts]))
    q = np.concatenate(quantities, -1)
    se = np.stack([p.mc_se for p in posts])
    flags = np.stack([p.unresolved_steps for p in posts])
    _, se_pool, unresolved, disagree = pool_answers(q, se, flags, z=z, slack=slack)
    record = {"runs": R, "seeds": seeds, "z": z, "slack": slack,
              "disagree_steps": [int(t) for t in np.flatnonzero(disagree)]}
    if R == 1:
        return replace(posts[0], meta={**posts[0].meta, "pooled": record})

    def total(name, dtype=float):
        vals = [getattr(p, name) for p in posts]
        return None if any(v is None or len(v) != T for v in vals) else np.stack(vals).astype(dtype).sum(0)

    le = np.stack([p.log_evidence for p in posts])
    draws = {}
    if all(p.draws for p in posts) and all(set(p.draws) == set(posts[0].draws) for p in posts):
        draws = {k: np.concatenate([p.draws[k] for p in posts], 0) for k in posts[0].draws}
    resampled = [list(p.meta.get("resampled") or []) for p in posts]
    meta = {**posts[0].meta, "pooled": record}
    if all(len(r) == T for r in resampled):
        meta["resampled"] = [bool(any(r[t] for r in resampled)) for t in range(T)]
    extra = {k: np.mean(np.stack([p.extra[k] for p in posts]), 0) for k in posts[0].extra
             if all(k in p.extra for p in posts)}
    return replace(posts[0], p_intention=_mean(posts, "p_intention"), p_known=_mean(posts, "p_known"),
                   p_kind_side=_mean(posts, "p_kind_side"), ess=total("ess"),
                   log_evidence=np.logaddexp.reduce(le, 0) - math.log(R), se=se_pool,
                   states=total("states", np.int64), draws=draws, meta=meta,
                   p_rationality=_mean(posts, "p_rationality"), p_goal_directed=_mean(posts, "p_goal_directed"),
                   unresolved=unresolved, particles=total("particles", np.int64),
                   islands_eff=total("islands_eff"), extra=extra)
