"""SIS against exact enumeration on episodes nobody picked: seeded heuristic-actor rollouts
(every seed kept unless the observer never sees an action), probabilistic mode, all three
perspectives, the heuristic likelihood at beta 1, 2 and 4.

The stated tolerance: SIS with 2,000 particles (one population, the default defensive
resampling) within ``TOL`` of exact at every step. On the 20 medium-world episodes the largest gap
with these seeds is 0.0117 (seed 5, beta 2, PublicSelf); with the SIS seeds shifted by 1,000,
2,000 and 3,000 it is 0.0124, 0.0191 and 0.0157 (``resample="posterior"``: 0.0218, 0.0259, 0.0341
and 0.0159), so the tolerance holds with little room on the hardest episodes (seeds 5 and 25).
The default run covers 10 small-world and 2 medium-world episodes; ``slow`` the issue's full
set (50 small-world and 20 medium-world episodes).
"""

import numpy as np
import pytest

from ppl_publicself import inference, models
from ppl_publicself.policies import HeuristicLikelihood

from _episodes import seeded_episodes

TOL = 0.02
BETAS = (1.0, 2.0, 4.0)
PERSPECTIVES = ("privateself", "btom", "publicself")


def _gaps(world, n, start, particles=2000):
    """Largest |SIS - exact| over steps for every (episode, beta, perspective), and the
    fraction of steps where the gap exceeds three reported standard errors."""
    out, outside, steps = [], 0, 0
    for i, ep in enumerate(seeded_episodes(world, n, start=start)):
        for beta in BETAS:
            for perspective in PERSPECTIVES:
                spec = models.make(perspective, belief="probabilistic", likelihood=HeuristicLikelihood(beta))
                exact = inference.infer(ep, spec, inference.Enumeration(draws=0))
                approx = inference.infer(ep, spec, inference.SIS(exact_states=0, particles=particles, seed=i, draws=0,
                                                                    max_particles=4 * particles))
                gap = np.abs(exact.p_apple - approx.p_apple)
                out.append((float(gap.max()), ep.seed, beta, perspective))
                outside += int((gap > 3 * approx.mc_se + 1e-9).sum())
                steps += len(gap)
                np.testing.assert_allclose(approx.p_intention.sum(1), 1.0, atol=1e-12)
    return out, outside / steps


def _report(world, gaps, frac):
    worst = max(gaps)
    print(f"{world}: largest gap {worst[0]:.4f} (seed {worst[1]}, beta {worst[2]}, {worst[3]}); "
          f"steps outside 3 s.e.: {frac:.3%}")
    return worst


@pytest.mark.parametrize("world, n, start", [
    ("small", 10, 1000), ("medium", 2, 0),
    pytest.param("small", 50, 0, marks=pytest.mark.slow),
    pytest.param("medium", 20, 0, marks=pytest.mark.slow)])
def test_sis_within_tolerance_of_exact_on_seeded_episodes(world, n, start):
    gaps, frac = _gaps(world, n, start=start)
    worst = _report(world, gaps, frac)
    assert worst[0] < TOL, worst
    assert frac < 0.05


def test_medium_world_has_every_episode_type_and_exact_runs():
    """The medium world is an anchor at realistic scale: exact probabilistic inference runs on
    its episodes (no state-space error) and the three episode types occur among seeded rollouts."""
    from ppl_publicself.paper.episodes import classify

    eps = seeded_episodes("medium", 40, start=0)
    kinds = {classify(ep) for ep in eps}
    assert {"simple", "blind", "misleading"} <= kinds, kinds
    spec = models.make("publicself", belief="probabilistic", likelihood=HeuristicLikelihood(2.0))
    post = inference.infer(eps[0], spec, inference.Enumeration(draws=0))
    assert (post.mc_se == 0).all() and post.n_states.max() > 1


SHARED = dict(populations="shared")


@pytest.mark.parametrize("settings", [pytest.param(dict(islands=1, **SHARED), marks=pytest.mark.slow),
                                      pytest.param(dict(islands=4, **SHARED), marks=pytest.mark.slow),
                                      pytest.param(dict(islands=1, expand_factor=1, max_candidates=100, **SHARED),
                                                   marks=pytest.mark.slow),
                                      pytest.param(dict(islands=1, resample="posterior", **SHARED), marks=pytest.mark.slow),
                                      dict(target_error=None),
                                      pytest.param(dict(target_error=None, expand_factor=1, max_candidates=100),
                                                   marks=pytest.mark.slow)],
                         ids=["genealogy", "islands", "genealogy-partial-expansion", "genealogy-posterior",
                              "jackknife", "jackknife-partial-expansion"])
def test_reported_standard_error_matches_the_error_over_seeds(settings, monkeypatch):
    """The standard error is validated against repeated runs, for the single-population
    (genealogy) estimator, for the islands' spread, and for the genealogy estimator where
    every site is only partly expanded (``expand_factor=1, max_candidates=100``: the
    importance-sampled expansions that the full world needs at the reproduction's particle
    count, see :class:`~ppl_publicself.inference._expand._PartialExpand`): on the first medium-world episodes,
    for every perspective where 100 particles are not exact, the mean reported standard error
    at the step where the root-mean-square error against exact enumeration over 12 seeds is
    largest (and above 0.001) lies between 0.4 and 3 times that error. (Measured: genealogy
    1.1 to 1.5, islands 0.7 to 1.1, partial expansions 1.1 to 2.5, and with
    ``resample="posterior"`` 0.7 to 2.0.)"""
    from ppl_publicself.inference import _expand

    partial_calls = []
    fc = _expand._fc_values
    monkeypatch.setattr(_expand, "_fc_values", lambda *a: partial_calls.append(1) or fc(*a))
    ratios = []
    for ep in seeded_episodes("medium", 5, start=0):
        for perspective in PERSPECTIVES:
            spec = models.make(perspective, belief="probabilistic", likelihood=HeuristicLikelihood(4.0))
            exact = inference.infer(ep, spec, inference.Enumeration(draws=0)).p_apple
            runs = [inference.infer(ep, spec, inference.SIS(exact_states=0, particles=100, seed=s, draws=0, **settings))
                    for s in range(12)]
            p = np.array([r.p_apple for r in runs])
            se = np.array([r.mc_se for r in runs])
            rmse = np.sqrt(((p - exact) ** 2).mean(0))
            t = int(np.argmax(rmse))
            if rmse[t] > 1e-3:  # errors far below any tolerance are too rare to estimate from 12 runs
                ratios.append((float(se[:, t].mean() / rmse[t]), ep.seed, perspective, t))
    print("mean s.e. / rmse:", [(round(r, 2), seed, persp) for r, seed, persp, _ in ratios])
    assert len(ratios) >= 3, "the test needs episodes where 100 particles are not exact"
    assert partial_calls or "expand_factor" not in settings, "partial expansions were not exercised"
    for r in ratios:
        assert 0.4 < r[0] < 3.0, r


NEW = dict(rationality_grid=(0.5, 1.0, 2.0, 4.0), epsilon=0.1, edge_actions=True, away_rule="looked",
           situation_prior="nearest_kind")


@pytest.mark.parametrize("world, n, start, particles", [
    ("small", 6, 1000, 240), ("medium", 2, 0, 400),
    pytest.param("medium", 8, 0, 2000, marks=pytest.mark.slow)])
def test_sis_within_tolerance_of_exact_with_the_new_latents_and_edge_rules(world, n, start, particles):
    """With the rationality grid (enumerated with the intention: Rao-Blackwellised, every particle
    carries a weight per (intention, rationality)), epsilon, the edges and the "looked" away rule
    on: SIS within three reported errors + 0.01 of exact for P(intention) and P(rationality) (the
    error covers both) and within ``TOL`` for P(goal-directed), at a
    particle count where SIS resamples (240 on the small world; at 60 the gaps reach 0.07 to 0.08
    with or without the new settings). ``slow``: 8 medium-world episodes at 2,000 particles
    (largest gap 0.004 with the new settings, 0.012 without; at 400 particles 0.033 and 0.078,
    both on seed 3)."""
    worst, resampled, outside, goal = 0.0, 0, -1.0, 0.0
    for i, ep in enumerate(seeded_episodes(world, n, start=start)):
        for perspective in ("btom", "publicself"):
            spec = models.make(perspective, belief="probabilistic", likelihood=HeuristicLikelihood(2.0), **NEW)
            exact = inference.infer(ep, spec, inference.Enumeration(draws=0))
            approx = inference.infer(ep, spec, inference.SIS(exact_states=0, particles=particles, seed=i, draws=0,
                                                              max_particles=4 * particles))
            resampled += int(np.any(approx.meta["resampled"]))
            # the band: within three reported errors + 0.01 at every step (the error is the
            # largest over P(apple) and every P(rationality)); P(goal-directed) within TOL
            band = 3 * approx.mc_se[:, None] + 0.01
            for name in ("p_intention", "p_rationality"):
                gap = np.abs(getattr(exact, name) - getattr(approx, name))
                outside = max(outside, float((gap - band).max()))
                worst = max(worst, float(gap.max()))
            goal = max(goal, float(np.abs(exact.p_goal_directed - approx.p_goal_directed).max()))
            np.testing.assert_allclose(approx.p_rationality.sum(1), 1.0, atol=1e-12)
    print(f"{world}: largest gap {worst:.4f} (furthest beyond 3 errors + 0.01: {outside:+.4f}); P(goal-directed) "
          f"{goal:.4f}; runs that resampled: {resampled}")
    assert outside <= 0 and goal < TOL
    assert resampled > 0, "SIS never resampled: the comparison would be vacuous"
