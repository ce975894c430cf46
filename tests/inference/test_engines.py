"""Engines: sampling against exact answers, determinism, results, bad input."""

import math

import numpy as np
import pytest
import torch

from ppl_publicself import InputError, inference, models
from ppl_publicself.inference import InferenceError

from _episodes import LIK, observed_episodes

PERSPECTIVES = ("privateself", "btom", "publicself")


def test_sis_is_exact_when_the_states_fit_and_says_so():
    """Fearnhead-Clifford resampling drops nothing while every island holds all states: SIS then
    equals enumeration (to rounding) and reports a zero standard error; with fewer particles than
    states it is approximate and reports a positive one."""
    ep = observed_episodes("small", n=3, min_observed=3, need_attributed=False)[1]
    spec = models.make("btom", belief="probabilistic", likelihood=LIK)
    exact = inference.infer(ep, spec, inference.Enumeration())
    n = int(exact.n_states.max())
    assert n > 4
    np.testing.assert_allclose(exact.p_intention.sum(1), 1.0, atol=1e-12)
    big = inference.infer(ep, spec, inference.SIS(exact_states=0, particles=4 * n, islands=4, seed=0, populations="shared"))
    np.testing.assert_allclose(big.p_intention, exact.p_intention, atol=1e-12)
    np.testing.assert_allclose(big.log_evidence, exact.log_evidence, atol=1e-9)
    assert (big.mc_se < 1e-12).all() and not any(big.meta["resampled"])
    small = inference.infer(ep, spec, inference.SIS(exact_states=0, particles=8, islands=4, seed=0, max_candidates=16, populations="shared"))
    assert small.mc_se.max() > 1e-6 and any(small.meta["resampled"])


def test_islands_and_settings_are_checked():
    ep = observed_episodes("full")[0]
    spec = models.make("btom", belief="probabilistic", likelihood=LIK)
    for bad in (dict(islands=0), dict(particles=3, islands=4), dict(islands=2.0), dict(site_values=1), dict(resample="prior"),
                dict(max_candidates=10)):
        with pytest.raises(InputError, match=next(iter(bad)) if "particles" not in bad else "islands"):
            inference.infer(ep, spec, inference.SIS(exact_states=0, **{"particles": 100, "populations": "shared", **bad}))


def test_same_seed_same_bits_and_other_seed_differs():
    ep = observed_episodes("full")[0]
    spec = models.make("publicself", belief="probabilistic", likelihood=LIK)
    a = inference.infer(ep, spec, inference.SIS(exact_states=0, particles=300, max_particles=300, seed=7))
    b = inference.infer(ep, spec, inference.SIS(exact_states=0, particles=300, max_particles=300, seed=7))
    c = inference.infer(ep, spec, inference.SIS(exact_states=0, particles=300, max_particles=300, seed=8))
    np.testing.assert_array_equal(a.p_intention, b.p_intention)
    np.testing.assert_array_equal(a.ess, b.ess)
    np.testing.assert_array_equal(a.draws["intention"], b.draws["intention"])
    assert not np.array_equal(a.draws["known"], c.draws["known"]) or not np.array_equal(a.ess, c.ess)


def test_particle_count_below_one_is_refused():
    ep = observed_episodes("full")[0]
    spec = models.make("btom", likelihood=LIK)
    for bad in (0, -3, 2.5):
        with pytest.raises(InputError, match="particles"):
            inference.infer(ep, spec, inference.SIS(exact_states=0, particles=bad))


def test_impossible_action_gives_a_clear_error_not_nan():
    ep = observed_episodes("full")[0]

    def never_forward(features, rationality=1.0):
        lp = torch.log_softmax(torch.zeros(features.shape[:-1] + (5,), dtype=features.dtype), -1)
        lp = lp.clone()
        lp[..., 0] = -math.inf
        return lp - torch.logsumexp(lp, -1, keepdim=True)

    assert 0 in ep.actions
    for engine in (inference.Enumeration(), inference.SIS(exact_states=0, particles=50, max_particles=50)):
        with pytest.raises(InferenceError, match=r"actions\[\d+\] = 0: this evidence has probability 0"):
            inference.infer(ep, models.make("privateself", likelihood=never_forward), engine)


def test_user_written_likelihood_is_checked():
    with pytest.raises(InputError, match="likelihood"):
        models.make("btom", likelihood=lambda f, r=1.0: torch.zeros(f.shape[:-1] + (5,)))  # not normalised
    with pytest.raises(InputError, match="likelihood"):
        models.make("btom", likelihood=lambda f, r=1.0: torch.zeros(3))


def test_results_dataframe_csv_and_arviz_roundtrip(tmp_path):
    import arviz as az
    import pandas as pd

    ep = observed_episodes("full")[0]
    post = inference.infer(ep, models.make("btom", belief="probabilistic", likelihood=LIK),
                           inference.SIS(exact_states=0, particles=200, max_particles=200, seed=0))
    df = post.to_dataframe()
    for col in ("t", "p_apple", "p_pear", "se", "ess", "states", "log_evidence"):
        assert col in df.columns
    assert len(df) == len(ep.actions)
    post.to_csv(tmp_path / "p.csv")
    back = pd.read_csv(tmp_path / "p.csv")
    np.testing.assert_allclose(back["p_apple"], post.p_apple, atol=1e-8)
    idata = post.to_inference_data()  # more in test_arviz.py
    np.testing.assert_array_equal(idata.probabilities["p_intention"].values[0], post.p_intention)
    assert idata.posterior["apple"].shape == (1, 200, len(ep.actions))
    idata.to_netcdf(tmp_path / "p.nc")
    again = az.from_netcdf(tmp_path / "p.nc")
    np.testing.assert_array_equal(again.probabilities["p_intention"].values, idata.probabilities["p_intention"].values)
    np.testing.assert_array_equal(again.posterior["apple"].values, idata.posterior["apple"].values)
    # equal-weight draws agree with the weighted probabilities
    freq = post.draws["intention"].mean(0)
    assert np.abs(freq - post.p_pear).max() < 0.15


def test_enumeration_refuses_state_spaces_that_are_too_big():
    ep = observed_episodes("full")[0]
    spec = models.make("btom", belief="probabilistic", likelihood=LIK)
    with pytest.raises(InferenceError, match=r"needs [\d,]+ states.*use the SIS engine"):
        inference.infer(ep, spec, inference.Enumeration(max_states=1000))


def test_lumping_exchangeable_fruits_is_exact(monkeypatch):
    """Keeping the cells of exchangeable fruits sorted is an exact lumping: on the first seeded
    medium-world episodes with a group of exchangeable fruits, exact enumeration gives the same
    posterior (intention and attributed knowledge) with and without it, on fewer states."""
    from _episodes import seeded_episodes

    from ppl_publicself.models.tom import TheoryOfMindModel
    from ppl_publicself.policies import HeuristicLikelihood

    checked = 0
    for ep in seeded_episodes("medium", 8, start=0):
        spec = models.make("btom", belief="probabilistic", likelihood=HeuristicLikelihood(2.0))
        lumped = inference.infer(ep, spec, inference.Enumeration(draws=0))
        with monkeypatch.context() as m:
            m.setattr(TheoryOfMindModel, "exchangeable", lambda self, t: [])
            plain = inference.infer(ep, spec, inference.Enumeration(draws=0))
        if plain.n_states.max() == lumped.n_states.max():
            continue  # no group of exchangeable fruits in this episode
        np.testing.assert_allclose(lumped.p_intention, plain.p_intention, atol=1e-12)
        np.testing.assert_allclose(lumped.p_known, plain.p_known, atol=1e-12)
        assert lumped.n_states.max() < plain.n_states.max()
        checked += 1
        if checked == 2:
            break
    assert checked >= 1, "the test needs an episode with exchangeable fruits"


def test_partial_expansion_keeps_heavy_values_and_is_unbiased():
    """Fearnhead-Clifford choice of M values per row (``_fc_values``) over random seeded rows:
    no value is chosen twice, every value with q >= kappa is kept with its own weight, exactly
    M values have positive weight where M or more values are possible, and the weighted
    indicator of every value has expectation q (within 5 Monte Carlo standard errors over
    4,000 repeats of each row; a value never drawn is bounded by sqrt(q) as its spread)."""
    from ppl_publicself.inference._resampling import _fc_values

    gen = torch.Generator().manual_seed(3)
    rows = torch.rand(12, 9, generator=gen, dtype=torch.float64) ** 3
    rows[0, 3:] = 0.0  # fewer positive values than M: all kept, exactly
    rows[1, 0] = 50.0  # one value far heavier than the rest
    q = rows / rows.sum(-1, keepdim=True)
    M, R = 4, 4000
    rep = q.repeat(R, 1)
    vals, corr = _fc_values(rep, M, gen)
    w = torch.exp(torch.log(rep.gather(-1, vals.T)) + corr.T).nan_to_num(0.0)  # effective weights (N, M)
    for i in range(0, len(rep), 997):  # no value twice among the kept
        kept = vals[:, i][w[i] > 0]
        assert len(set(kept.tolist())) == len(kept)
    n_pos = (rep > 0).sum(-1)
    assert torch.equal((w > 0).sum(-1), torch.clamp(n_pos, max=M))
    est = torch.zeros_like(rep).scatter_add_(-1, vals.T, w).reshape(R, *q.shape)
    mean, sd = est.mean(0), est.std(0)
    sd = torch.where(sd > 0, sd, q.sqrt())  # a value too light to be drawn in R repeats: its own bound
    assert bool(((mean - q).abs() <= 5 * sd / math.sqrt(R) + 1e-12).all())
    assert torch.allclose(est[:, 0, :3], q[0, :3].expand(R, 3))  # exact where everything fits
    assert torch.allclose(est[:, 1, 0], q[1, 0].expand(R))  # the heavy value, with its own weight


def test_candidate_factor_is_the_successor_budget_per_particle():
    """``candidate_factor=f`` is ``max_candidates = f * particles`` (the same bits, an identity of the
    two spellings), the default is 2 with per-hypothesis populations, and a larger budget weighs
    more successors within a step, so it changes the run where candidates are pruned."""
    ep = observed_episodes("full")[0]
    spec = models.make("btom", belief="probabilistic", likelihood=LIK)
    kw = dict(particles=64, target_error=None, seed=1, draws=0)
    default = inference.infer(ep, spec, inference.SIS(exact_states=0, **kw))
    two = inference.infer(ep, spec, inference.SIS(exact_states=0, candidate_factor=2, **kw))
    np.testing.assert_array_equal(default.p_intention, two.p_intention)
    np.testing.assert_array_equal(default.mc_se, two.mc_se)
    eight = inference.infer(ep, spec, inference.SIS(exact_states=0, candidate_factor=8, **kw))
    spelled = inference.infer(ep, spec, inference.SIS(exact_states=0, max_candidates=8 * 64, **kw))
    np.testing.assert_array_equal(eight.p_intention, spelled.p_intention)
    assert not np.array_equal(eight.p_intention, default.p_intention)
    assert inference.SIS(exact_states=0, candidate_factor=8).checked().candidate_factor == 8
    assert inference.SIS(exact_states=0, populations="shared").checked().candidate_factor == 16
