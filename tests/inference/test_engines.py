"""Engines: sampling against exact answers, determinism, results, bad input."""

import math

import numpy as np
import pytest
import torch

from ppl_publicself import InputError, inference, models
from ppl_publicself.inference import InferenceError

from _episodes import LIK, observed_episodes

PERSPECTIVES = ("privateself", "btom", "publicself")
TOL = 0.02  # the stated tolerance of SIS (2,000 particles) against exact enumeration


@pytest.mark.parametrize("perspective", PERSPECTIVES)
def test_sis_matches_enumeration_on_small_worlds(perspective):
    worst = 0.0
    moved = 0.0
    for i, ep in enumerate(observed_episodes("small", n=3, min_observed=3, need_attributed=False)):
        spec = models.make(perspective, belief="probabilistic", likelihood=LIK)
        exact = inference.infer(ep, spec, inference.Enumeration())
        approx = inference.infer(ep, spec, inference.SIS(particles=2000, seed=i))
        worst = max(worst, float(np.abs(exact.p_intention - approx.p_intention).max()))
        moved = max(moved, float(np.abs(exact.p_apple - 0.5).max()))
        np.testing.assert_allclose(approx.log_evidence, exact.log_evidence, atol=0.1)
    assert worst < TOL, worst
    assert moved > 0.0  # the episodes do carry evidence


def test_enumeration_is_normalised_and_sis_weights_are_sane():
    ep = observed_episodes("small", n=3, min_observed=3, need_attributed=False)[0]
    spec = models.make("publicself", belief="probabilistic", likelihood=LIK)
    exact = inference.infer(ep, spec, inference.Enumeration())
    np.testing.assert_allclose(exact.p_intention.sum(1), 1.0, atol=1e-12)
    assert np.isnan(exact.ess).all()
    approx = inference.infer(ep, spec, inference.SIS(particles=500, seed=0))
    assert ((approx.ess >= 1) & (approx.ess <= 500 + 1e-9)).all()


def test_same_seed_same_bits_and_other_seed_differs():
    ep = observed_episodes("full")[0]
    spec = models.make("publicself", belief="probabilistic", likelihood=LIK)
    a = inference.infer(ep, spec, inference.SIS(particles=300, seed=7))
    b = inference.infer(ep, spec, inference.SIS(particles=300, seed=7))
    c = inference.infer(ep, spec, inference.SIS(particles=300, seed=8))
    np.testing.assert_array_equal(a.p_intention, b.p_intention)
    np.testing.assert_array_equal(a.ess, b.ess)
    np.testing.assert_array_equal(a.draws["intention"], b.draws["intention"])
    assert not np.array_equal(a.draws["known"], c.draws["known"]) or not np.array_equal(a.ess, c.ess)


def test_particle_count_below_one_is_refused():
    ep = observed_episodes("full")[0]
    spec = models.make("btom", likelihood=LIK)
    for bad in (0, -3, 2.5):
        with pytest.raises(InputError, match="particles"):
            inference.infer(ep, spec, inference.SIS(particles=bad))


def test_impossible_action_gives_a_clear_error_not_nan():
    ep = observed_episodes("full")[0]

    def never_forward(features, rationality=1.0):
        lp = torch.log_softmax(torch.zeros(features.shape[:-1] + (5,), dtype=features.dtype), -1)
        lp = lp.clone()
        lp[..., 0] = -math.inf
        return lp - torch.logsumexp(lp, -1, keepdim=True)

    assert 0 in ep.actions
    for engine in (inference.Enumeration(), inference.SIS(particles=50)):
        with pytest.raises(InferenceError, match=r"actions\[\d+\] = 0: this action has probability 0"):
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
                           inference.SIS(particles=200, seed=0))
    df = post.to_dataframe()
    for col in ("t", "p_apple", "p_pear", "ess", "log_evidence"):
        assert col in df.columns
    assert len(df) == len(ep.actions)
    post.to_csv(tmp_path / "p.csv")
    back = pd.read_csv(tmp_path / "p.csv")
    np.testing.assert_allclose(back["p_apple"], post.p_apple, atol=1e-8)
    idata = post.to_inference_data()
    assert idata.posterior["intention"].shape == (1, 200, len(ep.actions))
    idata.to_netcdf(tmp_path / "p.nc")
    again = az.from_netcdf(tmp_path / "p.nc")
    np.testing.assert_array_equal(again.posterior["intention"].values, idata.posterior["intention"].values)
    # equal-weight draws agree with the weighted probabilities
    freq = post.draws["intention"].mean(0)
    assert np.abs(freq - post.p_pear).max() < 0.15


def test_enumeration_refuses_state_spaces_that_are_too_big():
    ep = observed_episodes("full")[0]
    spec = models.make("btom", belief="probabilistic", likelihood=LIK)
    with pytest.raises(InferenceError, match="use the SIS engine"):
        inference.infer(ep, spec, inference.Enumeration(max_states=1000))
