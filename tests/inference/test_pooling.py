"""inference.pool: independent runs pooled into one posterior whose error covers their spread and
whose flags mark where they disagree; checked on hand-made answers (the rule itself), on exact
runs (identities, labelled), and against exact enumeration on seeded episodes nobody picked, with a
sampler weak enough that single runs go wrong (so the check can fail)."""

from dataclasses import replace

import numpy as np
import pytest

from ppl_publicself import inference, models
from ppl_publicself.errors import InputError
from ppl_publicself.inference.pooling import pool_answers
from ppl_publicself.paper.episodes import shipped_episode
from ppl_publicself.policies import HeuristicLikelihood

from _episodes import seeded_episodes


@pytest.fixture(scope="module")
def runs():
    """Three SIS runs (seeds 0, 1, 2) of BToM on a shipped episode, small and fast."""
    ep = shipped_episode("misleading_pi_p")
    spec = models.make("btom", belief="probabilistic", rationality=2.0)
    return inference.infer_chains(ep, spec, inference.SIS(seed=0, particles=300, target_error=None), chains=3)


def _with(post, p_apple, se, unresolved=None):
    p = np.asarray(p_apple, float)
    return replace(post, p_intention=np.stack([p, 1.0 - p], 1), se=np.asarray(se, float),
                   unresolved=np.zeros(len(p), bool) if unresolved is None else np.asarray(unresolved, bool))


def test_runs_on_opposite_sides_with_zero_errors_are_flagged_and_get_an_error(runs):
    T = len(runs[0])
    one, zero = np.ones(T), np.zeros(T)
    a, b = _with(runs[0], one, zero), _with(runs[1], zero, zero)
    pooled = inference.pool([a, b])
    assert np.allclose(pooled.p_apple, 0.5)
    assert np.allclose(pooled.se, 0.5)  # sd of {1, 0} over sqrt(2): what the spread says
    assert pooled.unresolved_steps.all()
    assert pooled.meta["pooled"]["disagree_steps"] == list(range(T))


def test_runs_within_their_errors_are_not_flagged_for_it_and_the_error_is_the_larger_part(runs):
    T = len(runs[0])
    a = _with(runs[0], np.full(T, 0.40), np.full(T, 0.02))
    b = _with(runs[1], np.full(T, 0.45), np.full(T, 0.02))  # 0.05 apart, band 3 * 0.028 + 0.01 = 0.095
    pooled = inference.pool([a, b])
    assert not pooled.unresolved_steps.any()
    within, spread = np.sqrt(2 * 0.02 ** 2) / 2, np.std([0.40, 0.45], ddof=1) / np.sqrt(2)
    assert np.allclose(pooled.se, max(within, spread))
    # one run's own flag carries over
    c = _with(runs[1], np.full(T, 0.45), np.full(T, 0.02), unresolved=np.arange(T) == 3)
    assert np.flatnonzero(inference.pool([a, c]).unresolved_steps).tolist() == [3]


def test_the_band_is_the_sweeps_band():
    """|p_i - p_j| > z sqrt(se_i^2 + se_j^2) + slack, per step, on every quantity."""
    p = np.array([[0.5, 0.5, 0.5], [0.5, 0.58, 0.62]])
    se = np.array([[0.0, 0.02, 0.02], [0.0, 0.02, 0.02]])
    _, _, flag, apart = pool_answers(p, se, np.zeros((2, 3), bool))
    width = 3 * np.sqrt(2) * 0.02 + 0.01  # 0.0949
    assert apart.tolist() == [False, 0.08 > width, 0.12 > width] == [False, False, True]
    assert flag.tolist() == apart.tolist()
    # a second quantity (a rationality column) that disagrees flags the step too
    q = np.stack([p, np.array([[0.5, 0.1, 0.5], [0.5, 0.9, 0.5]])], -1)
    assert pool_answers(q, se, np.zeros((2, 3), bool))[3].tolist() == [False, True, True]


def test_one_run_pooled_is_that_run(runs):
    """An identity (no evidence): one run is returned as it is, with the record added."""
    one = inference.pool(runs[:1])
    for name in ("p_intention", "se", "unresolved", "particles", "log_evidence", "p_known"):
        assert np.array_equal(getattr(one, name), getattr(runs[0], name))
    assert one.meta["pooled"]["runs"] == 1


def test_exact_runs_pool_to_themselves():
    """An identity: exact enumeration gives the same answer in every run, so the pool is that
    answer with error 0 and no flags, and the evidence is the runs' own."""
    ep = shipped_episode("blind_pi_a")
    spec = models.make("publicself")
    posts = inference.infer_chains(ep, spec, inference.Enumeration(), chains=2)
    pooled = inference.pool(posts)
    assert np.array_equal(pooled.p_intention, posts[0].p_intention)
    assert (pooled.se == 0).all() and not pooled.unresolved_steps.any()
    np.testing.assert_allclose(pooled.log_evidence, posts[0].log_evidence, rtol=0, atol=1e-12)
    assert pooled.draws["intention"].shape[0] == 2 * posts[0].draws["intention"].shape[0]


def test_real_runs_pool_the_effort_and_the_evidence_and_the_same_bits_twice(runs):
    pooled = inference.pool(runs)
    assert np.array_equal(pooled.particles, sum(r.particles for r in runs))
    assert np.array_equal(pooled.states, sum(r.states for r in runs))
    le = np.stack([r.log_evidence for r in runs])
    np.testing.assert_allclose(pooled.log_evidence, np.log(np.exp(le).mean(0)), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(pooled.p_intention.sum(1), 1.0, atol=1e-12)
    assert pooled.meta["pooled"]["seeds"] == [0, 1, 2]
    again = inference.pool(runs)
    for name in ("p_intention", "se", "unresolved", "p_known", "p_kind_side", "log_evidence"):
        assert np.array_equal(getattr(again, name), getattr(pooled, name))
    # spread at least what the runs show, reported part at least what they report
    P = np.stack([r.p_apple for r in runs])
    assert (pooled.se >= P.std(0, ddof=1) / np.sqrt(3) - 1e-15).all()
    assert (pooled.se >= np.sqrt((np.stack([r.se for r in runs]) ** 2).sum(0)) / 3 - 1e-15).all()
    df = pooled.to_dataframe()
    assert df["particles"].tolist() == pooled.particles.tolist()
    attrs = pooled.to_inference_data(draws=False).attrs  # the ArviZ export says it is a pool, of which seeds
    assert (attrs["pooled_runs"], list(attrs["pooled_seeds"])) == (3, [0, 1, 2])


def test_runs_of_different_episodes_or_models_are_refused(runs):
    other = inference.infer(shipped_episode("blind_pi_a"), models.make("btom", belief="probabilistic"),
                            inference.SIS(seed=0, particles=100, target_error=None))
    with pytest.raises(InputError, match=r"posteriors\[1\]"):
        inference.pool([runs[0], other])
    pub = replace(runs[1], perspective="publicself")
    with pytest.raises(InputError, match=r"posteriors\[1\]\.perspective"):
        inference.pool([runs[0], pub])
    with pytest.raises(InputError, match="posteriors"):
        inference.pool([])
    with pytest.raises(InputError, match=r"posteriors\[0\]"):
        inference.pool(["not a posterior"])
    with pytest.raises(InputError, match="z"):
        inference.pool(runs, z=-1)
    with pytest.raises(InputError, match=r"posteriors\[1\].*same engine settings.*independent runs"):
        inference.pool([runs[0], runs[0]])  # one run twice is not two runs


def _against_exact(world, n, particles):
    """Steps outside exact's band (3 se + 0.01) that no flag marks: single runs (seed 3i) and pools
    of three (seeds 3i .. 3i + 2), on seeded heuristic-actor episodes, BToM and PublicSelf at beta
    1, 2 and 4, with one shared population (the earlier scheme, whose single runs can be wrong and
    sure of it: the case pooling is for)."""
    single = pooled = steps = 0
    for i, ep in enumerate(seeded_episodes(world, n, start=0)):
        for beta in (1.0, 2.0, 4.0):
            for perspective in ("btom", "publicself"):
                spec = models.make(perspective, belief="probabilistic", likelihood=HeuristicLikelihood(beta))
                exact = inference.infer(ep, spec, inference.Enumeration(draws=0)).p_apple
                posts = inference.infer_chains(ep, spec, inference.SIS(
                    populations="shared", particles=particles, exact_states=0, seed=3 * i, draws=0,
                    target_error=None), chains=3)
                p = inference.pool(posts)
                s = posts[0]
                single += int(((np.abs(s.p_apple - exact) > 3 * s.mc_se + 0.01) & ~s.unresolved_steps).sum())
                pooled += int(((np.abs(p.p_apple - exact) > 3 * p.mc_se + 0.01) & ~p.unresolved_steps).sum())
                steps += len(exact)
    print(f"{world}, {n} episodes, {particles} particles: unflagged steps outside exact's band "
          f"{single} of {steps} (single runs), {pooled} (pools of 3)")
    return single, pooled


@pytest.mark.parametrize("n", [3, pytest.param(10, marks=pytest.mark.slow)])
def test_pools_of_three_leave_no_step_outside_exact_unflagged_where_single_runs_do(n):
    """Measured: 3 (3 episodes) and 26 (10 episodes) of the single runs' steps lie outside the
    band unflagged at 10 particles, none of the pools'. Where every run is wrong alike no spread
    can show it (on the small world at 4 particles: 79 single, 15 pooled of 3,432 steps), so this
    is a measured property of these episodes, not a guarantee."""
    single, pooled = _against_exact("medium", n, 10)
    assert single > 0  # the sampler is weak enough for the check to mean something
    assert pooled == 0


def test_the_pool_at_t_ignores_the_future():
    """The pool of runs on the episode cut after t is the pool of the whole episode's runs up to t,
    to the bit (each run is causal and the rule reads step t alone, so this holds by construction:
    an identity, kept so that a pool that smoothed over steps would fail)."""
    ep = shipped_episode("misleading_pi_a")
    spec = models.make("publicself", belief="probabilistic")
    engine = inference.SIS(seed=4, particles=200, max_particles=400, exact_states=0)
    full = inference.pool(inference.infer_chains(ep, spec, engine, chains=3))
    for t in (4, 9):
        cut = inference.pool(inference.infer_chains(ep.prefix(t + 1), spec, engine, chains=3))
        for name in ("p_intention", "se", "unresolved", "p_known", "particles", "log_evidence"):
            np.testing.assert_array_equal(getattr(full, name)[: t + 1], getattr(cut, name), err_msg=name)
        assert cut.meta["pooled"]["disagree_steps"] == [s for s in full.meta["pooled"]["disagree_steps"] if s <= t]
