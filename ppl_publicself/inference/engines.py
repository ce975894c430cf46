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
  adapted to it where a site's values are all expanded (a site too large for that is expanded
  into some of its values, chosen by its own distribution before the action weighs them). The
  error comes from the replicate populations' jackknife; with the earlier shared population,
  every state remembers the random choices it survived, which gives each step's Monte Carlo
  standard error from the one run (:class:`_Lineage`).

Where the model declares groups of exchangeable fruits (:meth:`TheoryOfMindModel.exchangeable`:
fruits of one kind that the subject has seen alike so far), both engines keep each group's cells
sorted, so that the states that differ only in how the group's fruits are numbered are one state
(an exact lumping); when the evidence tells a group's fruits apart, every lumped state is
expanded back into its orderings with equal weights.

Pyro's own ``SMCFilter`` is not used: it does not support enumeration, and under
``poutine.enum`` it gives silently wrong weights.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import torch

from .._checks import SEED_MAX, whole
from ..errors import InputError
from ._hypotheses import _n_hyp
from ._forward import InferenceError, _forward
from .interface import check_model
from .results import Posterior

__all__ = ["Enumeration", "SIS", "InferenceError"]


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
    """Sequential importance sampling with an adapted proposal, optimal resampling, one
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
    makes the engine run again (from step 0, or from the exact prefix) with more particles (a fresh random stream): the power of
    two, at least 2, that ``se ~ 1 / sqrt(particles)`` says should reach the target there; and
    the answers from that step on come from the larger run; this repeats while the budget
    ``max_particles`` (default 16,000, or ``particles`` if more) allows. A pass that a larger one
    will follow stops at that step (its later answers would be replaced). The choice at step ``t`` reads steps up to ``t`` only, so the answers
    stay causal (a prefix of the episode gets the same bits). Steps still above the target are
    marked ``unresolved`` (:attr:`Posterior.unresolved`); ``target_error=None`` runs once.

    **After an unresolved step** (``flag_after``, default 2). The ``flag_after`` steps that follow
    a step above the target are marked unresolved too, whatever their ``se``. At an unresolved
    step the replicates disagree: some hold explanations of the actions that others lack. The
    next actions remove what told them apart, and the replicates can then agree while the
    states that explain those actions are missing from every one of them, so that their
    agreement is no evidence. A heuristic with a measured basis, not an error estimate: on the
    benchmark sweep every sampled answer outside three errors + 0.01 of exact enumeration that no
    flag marked came within two steps after an unresolved step (``docs/inference.md``). The flags
    of step ``t`` read steps up to ``t`` only; ``flag_after=0`` marks the steps above the target alone.

    **Exact prefix** (``exact_states``, default 20,000). Until the states outgrow ``max(exact_states,
    particles)`` at the end of a step (twice that within a step, eight times that successors of
    one site), the populations are one exact population, computed once; they split into the
    replicates (each resampled with its own uniform) at the first step that would exceed it, and
    nothing random is drawn before. Every effort level with the same bounds starts from the
    recorded start of that step instead of step 0, with the same bits as a pass from step 0. A
    larger ``exact_states`` keeps episodes exact further (``se`` 0 there) for more time per step;
    ``exact_states=0`` splits as soon as the states outgrow ``particles``.

    **Exact growth** (``exact_growth``, default 12). When the effort grows, the exact prefix grows
    with it: at every level above the first the populations stay one exact population up to
    ``max(exact_states, exact_growth * particles)`` states. A larger run costs about what an
    exact population of that size does, so where the states fit, the larger pass is exact there
    instead of sampled; where every replicate of the first pass lost an explanation (e.g. "the
    actor has not noticed the pears") before the split, the larger pass keeps it. A level starts
    from the checkpoint of a smaller one (its bounds are no smaller, so it is unsplit there too),
    with the same bits as its own pass from step 0 (the exact phase merges equal states after
    every site, whatever its bounds). ``exact_growth=0`` keeps ``exact_states`` at every level.

    **Exact reach** (``exact_reach``, default False). A grown pass whose exact phase ended at or
    before its first step of interest runs again from that step at the smallest larger level whose
    exact prefix holds the states it had then (within ``max_particles``), so that the seeds whose
    efforts grow to different levels are all exact where the states fit. Probed on the benchmark
    sweep and fresh episodes and not adopted (``docs/inference.md``): it removes the disagreements
    between seeds that grew differently, and leaves the first pass's sampled answers as they are.

    **Defaults** (``particles=2000``, ``exact_states=20000``). Chosen over the benchmark sweep's 30
    seeded full-world episodes and fresh ones of the same rule (``benchmarks/sweep.py``; the records
    are in ``docs/inference.md``): against the earlier 1,000 particles split at once, the gaps to exact
    enumeration shrink and the fresh episodes' steps outside the exact band disappear; on the larger
    episodes (a million states and more) both leave some steps outside it unflagged.
    ``exact_growth=12`` was added on the same sweep: fewer unexplained disagreements between seeds,
    fewer flags and far fewer unflagged steps outside exact beyond 100,000 states, for more time
    where the effort grows. Sampled answers can still be confidently wrong where the actions are
    explained by beliefs the populations dropped earlier (the records say where).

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
    weighted as importance samples; see :class:`_PartialExpand`). ``max_candidates`` (default
    ``candidate_factor`` per particle: 2 with per-hypothesis populations, 16 with a shared one)
    bounds the successors that the action weighs within one step. ``seed`` fixes
    every random draw; ``draws`` equal-weight samples per step are kept for ArviZ, from a random
    stream of their own (the posterior does not depend on ``draws``).
    """

    particles: int = 2000
    islands: int = 1
    seed: int = 0
    draws: int = 200
    max_candidates: int | None = None
    candidate_factor: int | None = None
    site_values: int = 4
    expand_factor: int = 4
    resample: str = "defensive"
    populations: str = "hypothesis"
    replicates: int = 8
    target_error: float | None = 0.02
    max_particles: int | None = None
    strata_share: float | None = None
    exact_states: int = 20000
    exact_growth: int = 12
    exact_reach: bool = False
    flag_after: int = 2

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
        ckpt: dict = {}  # the exact prefix, shared by the passes that split at the same point
        tgt = eng.target_error
        while True:
            # a pass that a larger one will follow ends at its first step from t0 on above the
            # target: the larger pass replaces every answer from that step on
            stop = None if tgt is None or n >= eng.max_particles else \
                (lambda t, rec, t0=t0: t >= t0 and not rec["se"][t] <= tgt)
            # a grown effort keeps its populations exact further: up to exact_growth x particles states
            xs = eng.exact_states if level == 0 else max(eng.exact_states, eng.exact_growth * n)
            r, d = _one_thread(lambda: self._pass(eng, model, progress, n, level, ckpt, stop, xs))
            r["particles"] = [n] * len(r["se"])
            if out is None:
                out, draws = r, d
            else:  # the answers from step t0 on come from the larger run
                for k, v in r.items():
                    out[k][t0:] = v[t0:]
                for k, v in d.items():
                    draws[k][t0:] = v[t0:]
            if tgt is None:
                break
            T = len(out["se"])
            if eng.exact_reach and level > 0:
                # a grown pass whose exact phase ended at or before its first step of interest: when
                # a larger level's exact prefix (exact_growth x particles) would hold the states it
                # had then, run that level from the same step, so the steps from t0 on are exact
                # there instead of sampled
                at = ckpt.get("split_at")
                cover = self._cover(eng, n, at[1]) if at is not None and at[0] <= t0 else None
                if cover is not None:
                    n, level = cover, level + 1
                    continue
            bad = [t for t in range(t0, T) if not out["se"][t] <= tgt]
            if not bad or n >= eng.max_particles:
                break
            # an error falls as 1 / sqrt(particles): grow by the power of two that should bring the
            # first unresolved step under the target (at least 2, at most to the budget)
            ratio = (min(out["se"][bad[0]], 0.5) / eng.target_error) ** 2
            grow = 2 ** max(1, math.ceil(math.log2(ratio))) if math.isfinite(ratio) else 2
            t0, n, level = bad[0], min(n * grow, eng.max_particles), level + 1
        out["unresolved"] = _flag(out["se"], tgt, eng.flag_after)
        return _result(model, eng, out, draws)

    @staticmethod
    def _cover(eng, n: int, states: int) -> int | None:
        """The smallest power-of-two multiple of ``n`` (within ``max_particles``) whose grown exact
        prefix holds ``states`` states, or None when none does (or ``n`` already does)."""
        m = n
        while max(eng.exact_states, eng.exact_growth * m) < states and 2 * m <= eng.max_particles:
            m *= 2
        return m if m > n and max(eng.exact_states, eng.exact_growth * m) >= states else None

    @staticmethod
    def _pass(eng, model, progress, n, level, checkpoint=None, stop=None, exact_states=None):
        split = eng.populations == "hypothesis"
        cap = eng.max_candidates if eng.max_candidates is not None else eng.candidate_factor * n
        cap = max(cap, n)
        n_isl = _n_hyp(model) * eng.replicates if split else eng.islands
        return _forward(eng, model, progress, exact=False, n_islands=n_isl,
                        per_island=max(1, n // n_isl), max_candidates=cap, max_expand=max(16 * cap, 1 << 20),
                        # level 0 resamples from the seed's own generator (the earlier scheme's bits are
                        # unchanged); every larger level has a stream of its own
                        gen=torch.Generator().manual_seed(eng.seed) if level == 0 else _stream(eng.seed, 0, level),
                        site_values=eng.site_values,
                        # per-hypothesis populations resample only once split, one hypothesis per
                        # island, where the defensive mixture is the weights themselves: not computed
                        expand_budget=eng.expand_factor * cap, defensive=eng.resample == "defensive" and not split,
                        replicates=eng.replicates if split else None, draw_gen=_stream(eng.seed, 1, level),
                        desc=f", {n:,} particles" if level else "", strata_share=eng.strata_share,
                        exact_states=(eng.exact_states if exact_states is None else exact_states) if split else 0,
                        checkpoint=checkpoint if split else None,
                        stop=stop)

    def checked(self) -> "SIS":
        """This engine with its settings checked, as plain ints (numpy integers are accepted)."""
        n = whole("particles", self.particles, "a whole number of particles >= 1", lo=1)
        islands = whole("islands", self.islands, f"a whole number of islands in 1..particles ({n}) "
                        "(1: one population, the default)", lo=1, hi=n)
        cap = None if self.max_candidates is None else \
            whole("max_candidates", self.max_candidates, f"a whole number >= particles ({n}), or None", lo=n)
        if self.candidate_factor is None:
            factor = 2 if self.populations == "hypothesis" else 16
        else:
            factor = whole("candidate_factor", self.candidate_factor, "a whole number >= 1 of successors per particle "
                           "that the action weighs within a step (when max_candidates is None), or None (2 with "
                           "per-hypothesis populations, 16 with a shared one)", lo=1)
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
        if not isinstance(self.exact_reach, bool):
            raise InputError("exact_reach", self.exact_reach, "True (a grown pass that turned sampled before its "
                             "first unresolved step runs again at the level whose exact prefix holds the states it "
                             "had then) or False (the default)")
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
        after = whole("flag_after", self.flag_after, "a whole number >= 0 of steps after an unresolved step that are "
                      "marked unresolved too (0: only the steps whose error is above the target)", lo=0)
        return replace(self, particles=n, islands=islands, seed=_seed(self.seed), draws=_draws(self.draws), flag_after=after,
                       max_candidates=cap, candidate_factor=factor, site_values=site_values, expand_factor=expand, replicates=reps,
                       target_error=tgt, max_particles=maxp, strata_share=share,
                       exact_states=whole("exact_states", self.exact_states, "a whole number >= 0 of states the "
                                          "populations may hold exactly before they split (0: `particles`)", lo=0),
                       exact_growth=whole("exact_growth", self.exact_growth, "a whole number >= 0: a grown effort's "
                                          "exact prefix holds up to exact_growth x particles states (0: exact_states)",
                                          lo=0))


def _flag(se: list, target: float | None, after: int) -> list[bool]:
    """The unresolved steps: those whose ``se`` is above ``target`` (or not a number), and the
    ``after`` steps that follow each (none without a target). Step ``t``'s flag reads steps up to
    ``t`` only."""
    above = [target is not None and not e <= target for e in se]
    return [any(above[max(0, t - after):t + 1]) for t in range(len(above))]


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
