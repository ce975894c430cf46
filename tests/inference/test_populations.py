"""Per-hypothesis populations, the replicates' jackknife error, effort that adapts, and the
separate random stream of the draws."""

import numpy as np
import pytest
import torch

from ppl_publicself import inference, models
from ppl_publicself.errors import InputError
from ppl_publicself.inference._forward import _jackknife, _t_factor

from _episodes import LIK, observed_episodes, seeded_episodes


class _Pts:
    def __init__(self, island):
        self.island = torch.as_tensor(island)


class _Model:
    hypothesis_group = torch.tensor([0, 1])


def _jk(weights):
    """``weights[h][r]``: replicate r's weight on hypothesis h (0 apple, 1 pear)."""
    w = torch.tensor(weights, dtype=torch.float64)
    K, R = w.shape
    island = torch.arange(K * R)
    return _jackknife(_Model(), _Pts(island), torch.log(w.reshape(-1) / w.sum()), K * R, R)


def test_jackknife_is_zero_only_when_the_replicates_agree():
    se, n_eff = _jk([[1.0] * 8, [3.0] * 8])
    assert se == 0.0 and n_eff == pytest.approx(8.0)
    se, _ = _jk([[1.0] * 7 + [1.1], [3.0] * 8])
    assert se > 0


def test_jackknife_sees_a_replicate_that_carries_the_answer_alone():
    """One replicate of eight found the explanation of apple (evidence e^-42) the others missed
    (e^-62), pear at e^-50 everywhere: the pooled answer is P(apple) ~ 1 and its delta-method
    error at the pooled answer is ~0; the jackknife's is large, and one replicate is effective."""
    a = [np.exp(-42.0)] + [np.exp(-62.0)] * 7
    se, n_eff = _jk([a, [np.exp(-50.0)] * 8])
    assert se > 0.3
    assert n_eff == pytest.approx(1.0, abs=1e-6)


def test_t_factor_makes_three_errors_a_99_7_percent_interval():
    from scipy.stats import t

    for R in (2, 4, 8, 16):
        assert t.cdf(3 * _t_factor(R), R - 1) == pytest.approx(0.99865, abs=1e-9)
    assert _t_factor(8) == pytest.approx(1.51, abs=0.01)


def test_sis_with_populations_is_exact_when_the_states_fit():
    ep = observed_episodes("small", n=3, min_observed=3, need_attributed=False)[1]
    for persp in ("btom", "publicself"):
        spec = models.make(persp, belief="probabilistic", likelihood=LIK)
        exact = inference.infer(ep, spec, inference.Enumeration(draws=0))
        n = int(exact.n_states.max())
        sis = inference.infer(ep, spec, inference.SIS(exact_states=0, particles=16 * 4 * n, seed=0, draws=0))
        np.testing.assert_allclose(sis.p_intention, exact.p_intention, atol=1e-12)
        np.testing.assert_allclose(sis.log_evidence, exact.log_evidence, atol=1e-9)
        assert (sis.mc_se == 0).all() and not sis.unresolved_steps.any()
        assert (sis.particles == 16 * 4 * n).all()  # nothing to grow


def test_no_hypothesis_loses_its_states_to_another():
    """Every population holds one hypothesis: its weight column alone is finite, so no resampling
    can leave a hypothesis of positive prior without states (the failure of a shared population)."""
    ep = seeded_episodes("medium", 1, start=5)[0]
    spec = models.make("publicself", belief="probabilistic", likelihood=LIK)
    post = inference.infer(ep, spec, inference.SIS(exact_states=0, particles=64, seed=0, draws=0, target_error=None))
    assert any(post.meta["resampled"])
    assert (post.p_intention > 0).all()
    assert np.isfinite(post.islands_eff).all() and (post.islands_eff >= 1 - 1e-9).all()


def test_effort_grows_until_the_target_and_flags_what_it_cannot_reach():
    ep = seeded_episodes("medium", 1, start=5)[0]
    spec = models.make("publicself", belief="probabilistic", likelihood=LIK)
    once = inference.infer(ep, spec, inference.SIS(exact_states=0, particles=32, seed=1, draws=0, target_error=None))
    tgt = 0.5 * float(once.mc_se.max())
    assert tgt > 0.001
    stuck = inference.infer(ep, spec, inference.SIS(exact_states=0, particles=32, seed=1, draws=0, target_error=tgt, max_particles=32))
    np.testing.assert_array_equal(stuck.p_intention, once.p_intention)  # no budget to grow: the same run
    np.testing.assert_array_equal(stuck.unresolved_steps, _after(stuck.mc_se > tgt, 2))
    assert stuck.unresolved_steps.any()
    grown = inference.infer(ep, spec, inference.SIS(exact_states=0, particles=32, seed=1, draws=0, target_error=tgt,
                                                    max_particles=32 * 64))
    first = int(np.flatnonzero(once.mc_se > tgt)[0])
    # the steps before the first one above the target keep the first run's answers, bit for bit
    np.testing.assert_array_equal(grown.p_intention[:first], once.p_intention[:first])
    assert grown.particles[first] > 32 and (grown.particles[:first] == 32).all()
    assert grown.unresolved_steps.sum() < stuck.unresolved_steps.sum()
    np.testing.assert_array_equal(grown.unresolved_steps, _after(~(grown.mc_se <= tgt), 2))


def _after(above: np.ndarray, k: int) -> np.ndarray:
    """``above`` and the ``k`` steps after each of its steps (written here, not taken from the engine)."""
    out = above.copy()
    for t in np.flatnonzero(above):
        out[t:t + k + 1] = True
    return out


def test_the_steps_after_an_unresolved_step_are_unresolved_too_and_nothing_else_changes():
    ep = seeded_episodes("medium", 1, start=5)[0]
    spec = models.make("publicself", belief="probabilistic", likelihood=LIK)
    once = inference.infer(ep, spec, inference.SIS(exact_states=0, particles=32, seed=1, draws=0, target_error=None))
    tgt = float(np.quantile(once.mc_se, 0.8))  # a few steps above it, most below
    runs = {k: inference.infer(ep, spec, inference.SIS(exact_states=0, particles=32, seed=1, draws=0, target_error=tgt,
                                                       max_particles=32, flag_after=k)) for k in (0, 1, 3)}
    above = runs[0].mc_se > tgt
    assert 0 < above.sum() < len(above) - 3
    np.testing.assert_array_equal(runs[0].unresolved_steps, above)
    for k, post in runs.items():
        np.testing.assert_array_equal(post.unresolved_steps, _after(above, k))
        np.testing.assert_array_equal(post.p_intention, runs[0].p_intention)  # the flags only
        np.testing.assert_array_equal(post.mc_se, runs[0].mc_se)
    assert runs[3].unresolved_steps.sum() > runs[1].unresolved_steps.sum() > above.sum()
    with pytest.raises(InputError, match="flag_after"):
        inference.SIS(flag_after=-1).run(spec.condition(ep))


def test_a_pass_that_a_larger_one_follows_ends_early_with_the_same_answers(monkeypatch):
    """A pass at a level below the budget stops at its first step above the target (the larger
    pass replaces every answer from there on). The posterior is the same bits as with every pass
    run to the end (an identity of the causal filter, checked here because the records of a
    stopped pass are spliced with the next one's), and the stopped pass did stop."""
    import ppl_publicself.inference._forward as fw
    from ppl_publicself.inference import engines

    ep = seeded_episodes("medium", 1, start=5)[0]
    spec = models.make("publicself", belief="probabilistic", likelihood=LIK)
    once = inference.infer(ep, spec, inference.SIS(exact_states=0, particles=32, seed=1, draws=50, target_error=None))
    tgt = 0.5 * float(once.mc_se.max())
    engine = inference.SIS(exact_states=0, particles=32, seed=1, draws=50, target_error=tgt, max_particles=32 * 64)
    lengths = []
    real = fw._forward

    def counting(*a, **kw):
        rec, draws = real(*a, **kw)
        lengths.append(len(rec["se"]))
        return rec, draws

    monkeypatch.setattr(engines, "_forward", counting)
    early = inference.infer(ep, spec, engine)
    assert len(lengths) >= 2 and lengths[0] < len(once) and lengths[-1] == len(once)
    lengths.clear()
    monkeypatch.setattr(engines, "_forward", lambda *a, **kw: counting(*a, **{**kw, "stop": None}))
    full = inference.infer(ep, spec, engine)
    assert all(n == len(once) for n in lengths)
    for f in ("p_intention", "p_known", "se", "ess", "log_evidence", "states", "particles", "unresolved_steps"):
        np.testing.assert_array_equal(getattr(early, f), getattr(full, f), err_msg=f)
    np.testing.assert_array_equal(early.draws["intention"], full.draws["intention"])


@pytest.mark.parametrize("engine", [
    inference.SIS(exact_states=0, particles=48, seed=4, max_particles=200),
    inference.SIS(exact_states=0, particles=48, seed=4, populations="shared"),
    inference.Enumeration(seed=4)], ids=["sis", "sis-shared", "exact"])
def test_the_posterior_does_not_depend_on_draws(engine):
    """The equal-weight draws come from a random stream of their own."""
    import dataclasses

    ep = seeded_episodes("medium", 1, start=5)[0]
    spec = models.make("btom", belief="probabilistic", likelihood=LIK)
    a = inference.infer(ep, spec, dataclasses.replace(engine, draws=0))
    b = inference.infer(ep, spec, dataclasses.replace(engine, draws=200))
    for f in ("p_intention", "p_known", "se", "ess", "log_evidence", "states"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    assert b.draws["intention"].shape[0] == 200 and not a.draws


def test_unresolved_reaches_the_csv_arviz_and_plot(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import pandas as pd

    ep = seeded_episodes("medium", 1, start=5)[0]
    spec = models.make("publicself", belief="probabilistic", likelihood=LIK)
    post = inference.infer(ep, spec, inference.SIS(exact_states=0, particles=16, seed=1, draws=0, target_error=0.001, max_particles=16))
    assert post.unresolved_steps.any()
    post.to_csv(tmp_path / "p.csv")
    df = pd.read_csv(tmp_path / "p.csv")
    np.testing.assert_array_equal(df["unresolved"].to_numpy().astype(bool), post.unresolved_steps)
    idata = post.to_inference_data(draws=False)
    np.testing.assert_array_equal(idata.sample_stats["unresolved"].values.reshape(-1), post.unresolved_steps)
    assert post.summary()["unresolved"].any()
    ax = post.plot()
    assert any("unresolved" in t.get_text() for t in ax.get_legend().get_texts())


def test_a_hypothesis_whose_every_population_died_is_no_answer():
    """All eight apple populations died (their states resampled away, then contradicted) while the
    pear ones live: P(apple) = 0 is a loss, not a refutation, and the error says so (0.5)."""
    se, n_eff = _jk([[1e-300 * 0] * 8, [1.0] * 8])
    assert se == 0.0  # without the prior's word, a zero looks like a refutation ...
    w = torch.tensor([[0.0] * 8, [1.0] * 8], dtype=torch.float64)
    se, _ = _jackknife(_Model(), _Pts(torch.arange(16)), torch.log(w.reshape(-1) / w.sum()), 16, 8,
                       possible=torch.tensor([True, True]))
    assert se == 0.5  # ... with a positive prior it is a lost hypothesis


class _StrataModel:
    """A stand-in model for the resampling: one state tensor, a stratum label per state."""
    state_event_dims = {"cell": 1}
    hypothesis_group = torch.tensor([0, 1])

    def strata(self, state):
        return state["cell"][:, 0]


def _particles(labels, weights, islands):
    from ppl_publicself.inference._particles import _Particles

    n = len(labels)
    cell = torch.stack([torch.as_tensor(labels), torch.arange(n)], 1).long()
    w = torch.as_tensor(weights, dtype=torch.float64)
    W = torch.stack([torch.log(w), torch.full_like(w, -float("inf"))], 1)  # one hypothesis per population
    return _Particles(_StrataModel(), {"cell": cell}, W, torch.as_tensor(islands).long())


def test_every_stratum_gets_the_same_selection_mass_within_an_island():
    from ppl_publicself.inference._resampling import _by_stratum

    pts = _particles([0, 0, 0, 1, 2, 0, 1], [0.5, 0.3, 0.1, 1e-9, 0.1 - 1e-9, 0.9, 0.1], [0, 0, 0, 0, 0, 1, 1])
    p = torch.tensor([0.5, 0.3, 0.1, 1e-9, 0.1 - 1e-9, 0.9, 0.1], dtype=torch.float64)
    q = _by_stratum(pts.model, pts.state, p, pts.island, 2)
    # island 0: strata {0, 1, 2} get 1/3 each, stratum 0 split as 5:3:1; island 1: 1/2 and 1/2
    np.testing.assert_allclose(q.numpy(), [5 / 27, 3 / 27, 1 / 27, 1 / 3, 1 / 3, 1 / 2, 1 / 2], rtol=1e-12)


def test_resampling_with_strata_is_unbiased_and_keeps_a_rare_stratum():
    """Each stratum's expected weight after Fearnhead-Clifford resampling with a strata share
    equals its weight before (over 1000 seeded resamplings, within 4 Monte Carlo errors), and the
    one state of a rare stratum (weight 1e-6 of 200) survives every time with the share 0.5, where
    the weights alone keep it about 1e-4 of the time."""
    rng = np.random.default_rng(0)
    n = 200
    labels = rng.integers(0, 3, n)
    labels[0] = 3
    w = rng.gamma(0.5, size=n)
    w[0] = 1e-6 * w.sum()
    pts = _particles(labels, w / w.sum(), [0] * n)
    before = np.array([float(w[labels == k].sum() / w.sum()) for k in range(4)])
    draws, kept_rare = [], 0
    for seed in range(1000):
        out, _ = pts.prune(20, torch.Generator().manual_seed(seed), 1, strata_share=0.5)
        lab = out.state["cell"][:, 0].numpy()
        wt = torch.exp(torch.logsumexp(out.W, 1)).numpy()
        draws.append([wt[lab == k].sum() for k in range(4)])
        kept_rare += int((lab == 3).any())
        assert len(out) <= 20
    draws = np.array(draws)
    err = draws.std(0) / np.sqrt(len(draws))
    assert (np.abs(draws.mean(0) - before) <= 4 * err + 1e-12).all(), (draws.mean(0), before, err)
    assert kept_rare == 1000
    plain = sum(int((pts.prune(20, torch.Generator().manual_seed(s), 1)[0].state["cell"][:, 0] == 3).any())
                for s in range(400))
    assert plain <= 2


def test_exact_states_keep_the_populations_exact_while_the_states_fit():
    """With ``exact_states`` at the episode's largest exact state count, a run of few particles
    never splits into replicates: the exact answer, with no error (an identity of the design, kept
    as a regression check)."""
    ep = seeded_episodes("medium", 1, start=5)[0]
    spec = models.make("publicself", belief="probabilistic", likelihood=LIK)
    exact = inference.infer(ep, spec, inference.Enumeration(draws=0))
    n = int(exact.n_states.max())
    sis = inference.infer(ep, spec, inference.SIS(particles=64, seed=0, draws=0, exact_states=n))
    np.testing.assert_allclose(sis.p_intention, exact.p_intention, atol=1e-12)
    assert (sis.mc_se == 0).all() and not sis.unresolved_steps.any()
    few = inference.infer(ep, spec, inference.SIS(exact_states=0, particles=64, seed=0, draws=0, target_error=None))
    assert (few.mc_se > 0).any()  # without them, 64 particles do split and carry an error


def test_a_larger_run_resumes_from_the_exact_prefix_with_the_same_bits():
    """Every effort level starts from the last step the populations began unsplit (recorded by
    the first pass) instead of step 0: the records are bit-identical to a pass from step 0."""
    ep = seeded_episodes("medium", 1, start=5)[0]
    spec = models.make("btom", belief="probabilistic", likelihood=LIK)
    model = spec.condition(ep)
    exact = inference.infer(ep, spec, inference.Enumeration(draws=0))
    eng = inference.SIS(particles=32, seed=3, draws=0, exact_states=int(exact.n_states.max()) // 4).checked()
    ckpt: dict = {}
    inference.SIS._pass(eng, model, False, eng.particles, 0, ckpt)
    assert ckpt and 0 < ckpt["t"] < len(ep.actions) - 1  # it split part-way
    resumed, _ = inference.SIS._pass(eng, model, False, 4 * eng.particles, 1, ckpt)
    fresh, _ = inference.SIS._pass(eng, model, False, 4 * eng.particles, 1, None)
    for k in ("p_intention", "se", "log_evidence", "states", "p_hypothesis"):
        np.testing.assert_array_equal(np.asarray(resumed[k]), np.asarray(fresh[k]), err_msg=k)


def test_a_pass_with_a_larger_exact_prefix_resumes_from_a_smaller_ones_checkpoint():
    """A grown effort (``exact_growth``) keeps its populations exact further: it starts from the
    checkpoint of a pass with smaller exact-phase bounds (unsplit there too) and gets the same
    bits as its own pass from step 0; it splits later than the smaller pass did."""
    ep = seeded_episodes("medium", 1, start=5)[0]
    spec = models.make("btom", belief="probabilistic", likelihood=LIK)
    model = spec.condition(ep)
    exact = inference.infer(ep, spec, inference.Enumeration(draws=0))
    small = int(exact.n_states.max()) // 8
    eng = inference.SIS(particles=32, seed=3, draws=0, exact_states=small).checked()
    ckpt: dict = {}
    inference.SIS._pass(eng, model, False, eng.particles, 0, ckpt)
    t_small = ckpt["t"]
    assert 0 < t_small < len(ep.actions) - 1
    resumed, _ = inference.SIS._pass(eng, model, False, 4 * eng.particles, 1, ckpt, None, 4 * small)
    assert ckpt["t"] > t_small  # the larger prefix reached further, and recorded where
    fresh, _ = inference.SIS._pass(eng, model, False, 4 * eng.particles, 1, None, None, 4 * small)
    for k in ("p_intention", "se", "log_evidence", "states", "p_hypothesis"):
        np.testing.assert_array_equal(np.asarray(resumed[k]), np.asarray(fresh[k]), err_msg=k)
    # a smaller prefix may not start from the larger one's checkpoint: it would split earlier
    again, _ = inference.SIS._pass(eng, model, False, eng.particles, 0, dict(ckpt))
    first, _ = inference.SIS._pass(eng, model, False, eng.particles, 0, None)
    np.testing.assert_array_equal(np.asarray(again["p_intention"]), np.asarray(first["p_intention"]))


@pytest.mark.slow
def test_a_grown_effort_resumed_is_the_same_bits_as_passes_from_step_0_on_a_full_world_episode():
    """On a full-world sweep episode whose effort grows to 16,000 particles (``exact_growth=12``:
    exact prefixes of 20,000 to 192,000 states), the levels that start from a smaller level's
    checkpoint give the same bits as a run whose every level starts from step 0. (Before the
    exact phase merged after every site, its merges depended on the particles, and this run
    differed by 1e-7.)"""
    from ppl_publicself.inference import _forward
    from ppl_publicself.paper.episodes import sweep_episodes

    ep = sweep_episodes(5)[13]
    spec = models.make("btom", belief="probabilistic")
    eng = inference.SIS(seed=1, draws=0, exact_growth=12)
    resumed = inference.infer(ep, spec, eng)
    assert resumed.particles.max() == 16000  # it grew, three levels
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(_forward, "_within", lambda saved, key: False)
        fresh = inference.infer(ep, spec, eng)
    np.testing.assert_array_equal(resumed.p_apple, fresh.p_apple)
    np.testing.assert_array_equal(resumed.mc_se, fresh.mc_se)


def test_exact_growth_is_checked():
    with pytest.raises(inference.InputError, match="exact_growth"):
        inference.SIS(exact_growth=-2).checked()


def test_exact_states_is_checked():
    with pytest.raises(inference.InputError, match="exact_states"):
        inference.SIS(exact_states=-1).checked()


@pytest.mark.parametrize("K", [1, 2, 6])
def test_a_rows_total_weight_is_logsumexp_to_the_bit(K):
    """``_row_lse`` skips the exponentials where no row holds more than one finite weight; the
    answer is still ``logsumexp``'s, bit for bit, on seeded random weights (dead rows included),
    and rows with several finite weights take logsumexp itself."""
    from ppl_publicself.inference._hypotheses import _row_lse

    g = torch.Generator().manual_seed(K)
    for trial in range(20):
        W = torch.randn(500, K, generator=g, dtype=torch.float64) * 40
        col = torch.randint(K, (500,), generator=g)
        single = torch.full_like(W, -float("inf"))
        single[torch.arange(500), col] = W[torch.arange(500), col]
        single[torch.rand(500, generator=g) < 0.1] = -float("inf")  # dead rows
        for x in (single, W):
            got = _row_lse(x)
            assert torch.equal(got, torch.logsumexp(x, 1)), (trial, K)


def test_the_resampling_sort_is_a_stable_argsort_of_its_keys():
    """``_argsort_key`` sorts non-negative float64 keys as their bit patterns (radix, faster); on
    seeded keys with ties, zeros (signed too) and the resampling's own key layout it is
    ``torch.argsort(stable=True)``, and keys with a negative or NaN entry take that sort itself."""
    from ppl_publicself.inference._resampling import _argsort_key

    g = torch.Generator().manual_seed(0)
    for trial in range(30):
        n = int(torch.randint(1, 5000, (1,), generator=g))
        isl = torch.randint(16, (n,), generator=g).double()
        p = torch.rand(n, generator=g, dtype=torch.float64)
        p[torch.rand(n, generator=g) < 0.3] = 0.0  # dead states: ties
        p[torch.rand(n, generator=g) < 0.1] = 1.0
        key = isl * 4.0 + (1.0 - p)
        key[torch.rand(n, generator=g) < 0.05] = -0.0
        assert torch.equal(_argsort_key(key), torch.argsort(key, stable=True)), trial
        bad = key.clone()
        bad[0] = -1.0 if trial % 2 else float("nan")
        assert torch.equal(_argsort_key(bad), torch.argsort(bad, stable=True)), trial


def test_strata_measure_is_the_same_bits_with_a_dense_or_a_sparse_table():
    """``_by_stratum`` sums each (island, stratum)'s mass in a dense table when the strata are few
    and through ``unique`` when the labels are sparse: the same partition gives the same bits."""
    from ppl_publicself.inference._resampling import _by_stratum

    g = torch.Generator().manual_seed(3)
    n, n_isl = 3000, 16
    lab = torch.randint(0, 6, (n,), generator=g)
    isl = torch.randint(0, n_isl, (n,), generator=g)
    p = torch.rand(n, generator=g, dtype=torch.float64)
    p[torch.rand(n, generator=g) < 0.2] = 0.0  # some dead states, some strata with no mass

    class Strata:
        def __init__(self, scale):
            self.scale = scale

        def strata(self, state):
            return lab * self.scale

    dense = _by_stratum(Strata(1), {}, p, isl, n_isl)
    sparse = _by_stratum(Strata(1 << 20), {}, p, isl, n_isl)  # span above the dense table's bound
    assert torch.equal(dense, sparse)
    for i in range(n_isl):  # each island's measure sums to 1 over its live strata
        assert float(dense[isl == i].sum()) == pytest.approx(1.0)


def test_merging_states_of_one_hypothesis_each_is_the_general_sum_to_the_bit():
    """``merge`` of per-hypothesis populations (every state weighs under one hypothesis, its
    island's) gives, to the bit, the shifted sum over every column of the equal states, and the
    distinct (island, state) rows in ``unique``'s order (the packed integer key of ``_group``
    agrees with row-wise ``unique``)."""
    import math

    from ppl_publicself.inference._particles import _Particles

    class Model:
        state_event_dims = {"cell": 1}
        state_radix = 5

    g = torch.Generator().manual_seed(7)
    n, K, R = 4000, 4, 3
    island = torch.randint(0, K * R, (n,), generator=g)
    cell = torch.randint(0, 5, (n, 3), generator=g)
    W = torch.full((n, K), -math.inf, dtype=torch.float64)
    W[torch.arange(n), island // R] = torch.randn(n, generator=g, dtype=torch.float64) * 20
    pts = _Particles(Model(), {"cell": cell}, W, island)
    out = pts.merge()
    # the general sum, computed here over every column
    key = torch.cat([island[:, None], cell], 1)
    uniq, inv = torch.unique(key, dim=0, return_inverse=True)
    U = len(uniq)
    assert len(out) == U < n
    m = torch.full((U, K), -math.inf, dtype=W.dtype).scatter_reduce(0, inv[:, None].expand(-1, K), W, "amax")
    safe = torch.where(torch.isfinite(m), m, torch.zeros_like(m))
    ref = torch.log(torch.zeros((U, K), dtype=W.dtype).index_add(0, inv, torch.exp(W - safe[inv]))) + safe
    assert torch.equal(out.W, ref)
    assert torch.equal(torch.cat([out.island[:, None], out.state["cell"]], 1), uniq)


def test_exact_reach_is_checked_and_covers_by_powers_of_two():
    """``SIS(exact_reach=...)`` takes a bool only; the level it reaches for is the smallest
    power-of-two multiple of the particles whose grown exact prefix holds the states, within
    ``max_particles``, and none when no level does or the current one already does."""
    with pytest.raises(inference.InputError, match="exact_reach"):
        inference.SIS(exact_reach=1).checked()
    eng = inference.SIS(exact_reach=True).checked()  # 2,000 particles, growth 12, budget 16,000
    assert inference.SIS._cover(eng, 2000, 100_000) == 16000  # 12 x 8,000 = 96,000 is short
    assert inference.SIS._cover(eng, 2000, 96_000) == 8000
    assert inference.SIS._cover(eng, 4000, 30_000) is None  # 4,000 already holds it (48,000)
    assert inference.SIS._cover(eng, 2000, 200_000) is None  # beyond 12 x 16,000
