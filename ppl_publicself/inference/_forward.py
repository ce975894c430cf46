"""One pass of the forward algorithm both engines share (:func:`_forward`), its per-step
summaries and the replicates' jackknife standard error."""

from __future__ import annotations

import functools
import math

import torch

from ..errors import InputError
from ._expand import _flatten, _PartialExpand, _site_logs, _trace
from ._hypotheses import _by_group, _hyp_group, _n_groups, _n_hyp, _row_lse
from ._lineage import _Lineage
from ._particles import _Particles
from ._resampling import _prepare, _selection_measure
from .interface import RECORD_KEYS


class InferenceError(InputError):
    """The data cannot be explained by the model (every weight vanished), or the engine cannot run."""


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
    wp = _row_lse(W)  # (N,)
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


def _split(pts, model, K: int, R: int, per_island: int, gen: torch.Generator, strata_share: float):
    """One population holding every hypothesis's weight, split into ``K * R`` islands and each
    resampled down to ``per_island`` states: island ``h * R + r`` holds the states of positive
    weight under hypothesis ``h``, with that weight only, divided by ``R``, resampled with the
    island's own uniform (Fearnhead-Clifford, as :meth:`_Particles.prune`). The ``R`` replicates
    of a hypothesis share one selection measure and its sorts, so the population is never copied
    ``K * R`` times."""
    pts = pts.merge()
    u = torch.rand(K * R, generator=gen, dtype=torch.float64)  # one uniform per island, in island order
    rows, cols, shifts, isl = [], [], [], []
    for h in range(K):
        idx = torch.nonzero(torch.isfinite(pts.W[:, h])).flatten()
        n = len(idx)
        if n == 0:
            continue
        if n <= per_island:
            for r in range(R):
                rows.append(idx)
                shifts.append(torch.zeros(n, dtype=pts.W.dtype))
                isl.append(torch.full((n,), h * R + r, dtype=torch.long))
            cols += [h] * R
            continue
        W = torch.full((n, K), -math.inf, dtype=pts.W.dtype)
        W[:, h] = pts.W[idx, h]
        zero = torch.zeros(n, dtype=torch.long)
        sub = _Particles(model, {k: (v[idx] if k in model.state_event_dims else v) for k, v in pts.state.items()},
                         W, zero)
        prep = _prepare(_selection_measure(sub, 1, False, strata_share), zero, torch.tensor([n]), per_island,
                        torch.zeros(n, dtype=pts.W.dtype))
        # the R replicates share everything but their uniform: the states kept for sure, and the
        # light states' strata bounds and reweighting (the same values _draw computes, once)
        order, sure, light, rest_cum, k_g, ps, _, _ = prep
        sure_pos = torch.nonzero(sure).flatten()
        light_pos = torch.nonzero(light).flatten()
        hi, lo = (rest_cum / k_g)[light_pos], ((rest_cum - ps) / k_g)[light_pos]
        lshift = (torch.log(k_g) - torch.log(ps))[light_pos]
        for r in range(R):
            ur = u[h * R + r]
            chosen = torch.floor(hi - ur) > torch.floor(lo - ur)
            sel = order[torch.cat([sure_pos, light_pos[chosen]])]
            srt = torch.argsort(sel)
            rows.append(idx[sel[srt]])
            shifts.append(torch.cat([torch.zeros(len(sure_pos), dtype=ps.dtype), lshift[chosen]])[srt])
            isl.append(torch.full((len(sel),), h * R + r, dtype=torch.long))
            cols.append(h)
    n_per = torch.tensor([len(x) for x in rows])
    rows_t = torch.cat(rows)
    col = torch.repeat_interleave(torch.tensor(cols), n_per)
    out = pts.take(rows_t)
    W = torch.full_like(out.W, -math.inf)
    W[torch.arange(len(rows_t)), col] = out.W[torch.arange(len(rows_t)), col] - math.log(R) + torch.cat(shifts)
    return _Particles(model, out.state, W, torch.cat(isl))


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


def _forward(engine, model, progress: bool, *, exact: bool, n_islands: int, per_island: int | None,
             max_candidates: int, max_expand: int, gen: torch.Generator, site_values: int | None = None,
             expand_budget: int | None = None, defensive: bool = False, replicates: int | None = None,
             draw_gen: torch.Generator | None = None, desc: str = "", strata_share: float = 0.0,
             exact_states: int = 0, checkpoint: dict | None = None, stop=None):
    """One pass of the forward algorithm; returns its per-step records and draws.

    ``stop(t, rec)``, if given, is asked after every step ``t`` (with the records so far) whether
    the pass may end there: the records then hold steps ``0 .. t`` only. The filter is causal, so
    they are the same bits as the first ``t + 1`` steps of a full pass.

    ``checkpoint`` (a dict, SIS with replicates): a pass records there the start of the last step
    its one exact population began unsplit; a later pass with the same exact-phase bounds, or
    larger ones (:func:`_within`), starts from it instead of step 0. Nothing random is drawn before the split, so it gets the same
    posterior as a pass from step 0 (its ``draws`` come from where its own stream stands).

    ``replicates=R`` (SIS) gives every enumerated hypothesis ``R`` populations of its own
    (``n_islands = K * R`` islands; island ``j`` holds hypothesis ``j // R`` only), so that no
    hypothesis can lose the states that explain it to another's resampling; ``se`` is then the
    jackknife over the ``R`` independent replicates (see :func:`_summarise`). Until they split, the
    populations are one exact population of at most ``max(exact_states, per_island * K * R)`` states
    at the end of a step (twice that within one, eight times that successors of one site)."""
    from tqdm.auto import tqdm

    run = _Pass(engine, model, exact=exact, n_islands=n_islands, per_island=per_island,
                max_candidates=max_candidates, max_expand=max_expand, gen=gen, site_values=site_values,
                expand_budget=expand_budget, defensive=defensive, replicates=replicates,
                draw_gen=gen if draw_gen is None else draw_gen, strata_share=strata_share, exact_states=exact_states)
    prev_groups: list = []  # groups of exchangeable fruits whose cells the states keep sorted
    start = 0
    if checkpoint is not None and run.key is not None and _within(checkpoint.get("key"), run.key):
        start, prev_groups = run.restore(checkpoint)
    for t in tqdm(range(start, model.n_steps), desc=f"{model.name} ({engine.name}{desc})", unit="step",
                  disable=not progress, leave=False, initial=start, total=model.n_steps):
        if checkpoint is not None and not run.split and run.key is not None:
            run.snapshot(checkpoint, t, prev_groups)
        run.resampled, run.t = False, t
        groups = _groups(model, t)
        if groups != prev_groups:
            run.pts = run.pts.unlump(prev_groups, groups)
        subs = model.substeps(t)
        part_used = False
        for i, sub in enumerate(subs):
            part_used = run.substep(t, subs, i, groups, part_used)
        prev_groups = groups
        run.end_step(t, groups)
        if stop is not None and stop(t, run.rec):
            break
    if exact:
        run.rec["ess"] = [float("nan")] * len(run.rec["ess"])
    if checkpoint is not None:
        checkpoint["split_at"] = run.split_at  # this pass's (step, states) where it split, or None
    return run.rec, run.draws


def _within(saved, key) -> bool:
    """Whether a pass whose exact phase has the bounds ``key`` may start from a checkpoint
    recorded under ``saved``: the same hypotheses and replicates, and no bound smaller. The exact
    phase's arithmetic does not depend on its bounds, only where it ends does, and larger bounds
    end it no earlier, so such a pass is still exact and unsplit at the checkpoint's step."""
    if saved is None:
        return False
    *bounds, K, R = key
    *had, K0, R0 = saved
    return (K, R) == (K0, R0) and all(b >= a for a, b in zip(had, bounds))


class _Pass:
    """The state of one forward pass: the particles, whether the per-hypothesis populations have
    split yet, whether any hypothesis of positive probability was dropped (``lost``), and the
    records so far."""

    def __init__(self, engine, model, *, exact, n_islands, per_island, max_candidates, max_expand, gen,
                 site_values, expand_budget, defensive, replicates, draw_gen, strata_share, exact_states=0):
        self.engine, self.model, self.exact, self.per_island = engine, model, exact, per_island
        self.max_candidates, self.max_expand, self.gen, self.draw_gen = max_candidates, max_expand, gen, draw_gen
        self.site_values, self.expand_budget, self.defensive = site_values, expand_budget, defensive
        self.replicates, self.strata_share = replicates, strata_share
        self.partial = None if site_values is None else _PartialExpand(site_values, -3, gen)
        self.rec = {k: [] for k in RECORD_KEYS}
        self.draws: dict = {"intention": []}
        self.lost = self.resampled = False
        self.t, self.split_at = 0, None
        self.K = K = _n_hyp(model)
        state: dict = {}
        tr = _trace(lambda: model.init(state, 1), -2)
        site = tr.nodes[model.hypothesis_site]
        self.prior = site["fn"].log_prob(site["value"]).reshape(-1).double()
        state, inc, _ = _flatten(model, state, _site_logs(tr, skip=model.hypothesis_site), 1)
        m = model.state_event_dims
        # per-hypothesis populations start as one exact population holding every hypothesis's weight;
        # they split (see _split) at the first random approximation, so while the states fit the
        # answer is exact and computed once, not once per replicate
        self.split = replicates is None
        if replicates is not None:
            n_islands, self.budget = 1, max(per_island * K * replicates, exact_states)
            # the exact phase's bounds within a step, as the exact engine's (candidate_factor 8)
            self.ex_cand = max(max_candidates, 2 * self.budget)
            self.ex_expand = max(max_expand, 8 * self.budget)
            self.ex_expand_budget = max(expand_budget or 0, 8 * self.budget)
        # what the exact phase depends on: passes with the same key split at the same point
        self.key = None if replicates is None else (self.budget, self.ex_cand, self.ex_expand, self.ex_expand_budget,
                                                    self.K, replicates)
        self.n_islands = n_islands
        state = {k: (v.expand((n_islands,) + v.shape[1:]).clone() if k in m else v) for k, v in state.items()}
        W = (self.prior[None, :] + inc - math.log(n_islands)).expand(n_islands, K).clone()
        self.pts = _Particles(model, state, W, torch.arange(n_islands))
        self.lineage = None if exact or n_islands > 1 or replicates is not None else _Lineage()

    def snapshot(self, into: dict, t: int, groups: list) -> None:
        """Record the start of step ``t`` (the states are never changed in place: a reference will do)."""
        into.update(key=self.key, t=t, groups=list(groups), pts=self.pts, lost=self.lost,
                    rec={k: list(v) for k, v in self.rec.items()}, draws={k: list(v) for k, v in self.draws.items()})

    def restore(self, ckpt: dict):
        """Continue from a :meth:`snapshot`; returns its step and groups."""
        self.pts, self.lost = ckpt["pts"], ckpt["lost"]
        self.rec = {k: list(v) for k, v in ckpt["rec"].items()}
        self.draws = {k: list(v) for k, v in ckpt["draws"].items()}
        return ckpt["t"], list(ckpt["groups"])

    def split_now(self, pts):
        """Split the one exact population into the per-hypothesis replicates (and resample them)."""
        self.split_at = (self.t, len(pts))  # where the exact phase ended, and its states then
        self.split, self.n_islands, self.resampled = True, self.K * self.replicates, True
        return _split(pts, self.model, self.K, self.replicates, self.per_island, self.gen, self.strata_share)

    def prune(self, pts, per_island: int):
        """Resample every island down to ``per_island`` states (what is dropped is lost)."""
        pts, pruned = pts.prune(per_island, self.gen, self.n_islands, self.lineage, self.defensive, self.strata_share)
        self.resampled = self.resampled or pruned
        return pts, pruned

    def _n_active(self, sub, pts) -> int:
        active = sub.active(pts.state)
        return len(pts) if active is None else int(active.sum())

    def _too_many(self, t: int, n: int, what: str) -> None:
        """The exact engine's memory guard: more than ``max_states`` states (or than its
        successors' budget) would be needed."""
        raise InferenceError("max_states", self.engine.max_states,
                             f"exact enumeration needs {n:,} {what} at step {t}; use the SIS engine, a smaller world, "
                             "or raise max_states")

    def substep(self, t: int, subs: list, i: int, groups: list, part_used: bool) -> bool:
        """Expand the particles by ``subs[i]``, merge, and keep them within the budgets; returns
        whether a partial expansion was used in the step so far."""
        sub, pts = subs[i], self.pts
        n_act = self._n_active(sub, pts)
        part = None
        whole_ = not self.split  # the one exact population, with the exact phase's bounds
        if whole_ and self.partial is not None and len(pts) + n_act * (sub.branching - 1) > self.ex_expand_budget:
            pts = self.split_now(pts)  # a partial expansion is random: the replicates start here
            n_act = self._n_active(sub, pts)
            whole_ = False
        if not whole_ and self.partial is not None and len(pts) + n_act * (sub.branching - 1) > self.expand_budget:
            # the full expansion does not fit: expand each state into as many values as fit
            part = self.partial
            part.values = max(self.site_values, self.expand_budget // max(n_act, 1))
        part_used = part_used or (part is not None and part.values < sub.branching)
        self.lost = self.lost or part_used
        width = sub.branching if part is None else min(sub.branching, part.values)
        n_new = len(pts) + n_act * (width - 1)
        if not self.split and n_new > self.ex_expand:
            pts = self.split_now(pts)
            n_new = len(pts) + self._n_active(sub, pts) * (width - 1)
        if n_new > (self.max_expand if self.split else self.ex_expand):
            # memory guard: never hold more than max_expand successors at once
            if self.exact:
                self._too_many(t, len(pts), f"states times up to {sub.branching} values of {sub.name} ({n_new:,} "
                                            f"successors, more than {self.max_expand:,})")
            pts, pruned = self.prune(pts, max(1, self.max_expand // (width * self.n_islands)))
            self.lost = self.lost or pruned
        pts = pts.apply(sub, part, self.lineage)
        if sub.branching > 1:
            # equal states from one site's values are merged with the next site's (when it
            # expands too and the successors fit; the exact phase merges after every site, so
            # that its arithmetic does not depend on its bounds); after the step's last site, the cells of
            # exchangeable fruits are sorted first (sorted earlier, a fruit could be offered
            # a second chance to be noticed within the step)
            last = not any(s.branching > 1 for s in subs[i + 1:])
            if last or not (subs[i + 1].branching > 1 and self.split and n_new <= self.max_candidates):
                pts = pts.sort_groups(groups) if last else pts.merge()
        _check_alive(pts, self.model, t, self.lost)
        if not self.exact and len(pts) > (self.max_candidates if self.split else self.ex_cand):
            # within a step, keep at most max_candidates successors (the heaviest, and an
            # unbiased resample of the rest) before the action weighs them
            if not self.split:
                pts = self.split_now(pts)
            pts, pruned = self.prune(pts, max(1, self.max_candidates // self.n_islands))
            self.lost = self.lost or pruned
        if self.exact and len(pts) > self.engine.max_states:
            self._too_many(t, len(pts), f"states (after {sub.name})")
        self.pts = pts
        return part_used

    def end_step(self, t: int, groups: list) -> None:
        """Record step ``t``'s answer, then resample for the next step where the budget says so."""
        pts, rep = self.pts, self.replicates
        if self.exact and len(pts) > self.engine.max_states:  # (a step may only unlump states)
            self._too_many(t, len(pts), "states")
        _check_alive(pts, self.model, t, self.lost)
        lz = _summarise(self.model, pts, t, self.rec, self.draws, self.draw_gen, self.engine.draws, self.n_islands,
                        self.exact or not self.split, self.lineage, groups,
                        rep if self.split and rep is not None else None, torch.isfinite(self.prior))
        if not self.split:  # still one exact population: every replicate would agree
            self.rec["islands_eff"][-1] = float(rep)
        self.rec["log_evidence"].append(float(lz))
        if not self.split and len(pts) > self.budget:
            pts = self.split_now(pts)
        elif self.per_island is not None and self.split:
            pts, _ = self.prune(pts, self.per_island)
        self.rec["resampled"].append(self.resampled)
        self.lost = self.lost or self.resampled
        self.pts = pts
