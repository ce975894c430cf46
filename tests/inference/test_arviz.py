"""The ArviZ export: exact probabilities, the sampler's own diagnostics, data and attributes."""

import json
import warnings

import numpy as np
import pytest

from ppl_publicself import InputError, __version__, inference, models
from ppl_publicself.paper.episodes import shipped_episode

NAME = "blind_pi_a"  # the observer loses sight of the actor: steps it does not see


def _az():
    with warnings.catch_warnings():  # ArviZ 0.23 announces its 1.0 refactor on import
        warnings.simplefilter("ignore", FutureWarning)
        import arviz as az
    return az


def _summary(idata, **kw):
    """``az.summary``, without numpy's warning that the sd of one value has no degrees of freedom."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return _az().summary(idata, round_to="none", **kw)


@pytest.fixture(scope="module")
def episode():
    return shipped_episode(NAME)


@pytest.fixture(scope="module")
def sis(episode):
    spec = models.make("publicself", belief="probabilistic", likelihood="heuristic")
    return inference.infer(episode, spec, inference.SIS(particles=100, max_particles=100, seed=3, draws=50))


@pytest.fixture(scope="module")
def exact(episode):
    return inference.infer(episode, models.make("publicself", likelihood="heuristic"), inference.Enumeration())


def test_posterior_holds_the_probabilities_themselves_on_labelled_coordinates(sis):
    idata = sis.to_inference_data()
    post = idata.posterior
    T = len(sis)
    assert post["p_intention"].dims == ("chain", "draw", "step", "intention")
    assert post["p_intention"].shape == (1, 1, T, 2)
    assert list(post["intention"].values) == ["apple", "pear"]
    np.testing.assert_array_equal(post["step"].values, np.arange(T))
    np.testing.assert_array_equal(post["p_intention"].values[0, 0], sis.p_intention)  # bit for bit
    np.testing.assert_array_equal(post["p_intention"].sel(intention="apple").values[0, 0], sis.p_apple)
    assert list(post["fruit"].values) == [f"{f}_{k}" for f, k in enumerate(sis.fruit_kinds)]
    np.testing.assert_array_equal(post["p_known"].values[0, 0], sis.p_known)
    assert post["p_kind_side"].dims[2:] == ("step", "kind", "side")
    assert list(post["side"].values) == ["left", "right"]
    np.testing.assert_array_equal(post["p_kind_side"].values[0, 0], sis.p_kind_side)
    assert "description" in post["p_intention"].attrs


def test_sample_stats_are_the_samplers_own_ess_and_monte_carlo_error(sis):
    stats = sis.to_inference_data().sample_stats
    assert stats["ess"].dims == ("chain", "draw", "step")
    np.testing.assert_array_equal(stats["ess"].values[0, 0], sis.ess)
    np.testing.assert_array_equal(stats["mc_se"].values[0, 0], sis.mc_se)
    assert (sis.mc_se > 0).any() and (sis.ess < 100).any()  # an approximate run: there is something to report
    np.testing.assert_array_equal(stats["log_evidence"].values[0, 0], sis.log_evidence)
    np.testing.assert_allclose(np.cumsum(stats["log_evidence_increment"].values[0, 0]), sis.log_evidence,
                               rtol=0, atol=1e-9)
    np.testing.assert_array_equal(stats["states"].values[0, 0], sis.n_states)
    np.testing.assert_array_equal(stats["resampled"].values[0, 0], sis.meta["resampled"])


def test_exact_export_has_zero_standard_error_and_no_sample_size(exact):
    idata = exact.to_inference_data()
    assert (idata.sample_stats["mc_se"].values == 0).all()
    assert np.isnan(idata.sample_stats["ess"].values).all()
    assert not idata.sample_stats["resampled"].values.any()
    np.testing.assert_array_equal(idata.posterior["p_intention"].values[0, 0], exact.p_intention)
    table = exact.summary()
    assert (table["mcse_mean"] == 0).all() and table["ess"].isna().all()


def test_observed_data_are_the_actions_the_subject_saw(sis, episode):
    obs = sis.to_inference_data().observed_data
    seen = sis.action_observed.astype(bool)
    assert obs["action"].dims == ("step",) and not seen.all() and seen.any()
    np.testing.assert_array_equal(obs["action"].values[seen], np.asarray(episode.actions)[seen])
    assert (obs["action"].values[~seen] == -1).all()
    np.testing.assert_array_equal(obs["action_observed"].values, seen)
    np.testing.assert_array_equal(obs["witnessed"].values, sis.witnessed.astype(bool))


def test_attrs_name_the_model_the_engine_and_the_episode(sis, episode):
    attrs = sis.to_inference_data().attrs
    assert attrs["inference_library"] == "ppl_publicself" and attrs["inference_library_version"] == __version__
    assert (attrs["perspective"], attrs["belief"], attrs["engine"]) == ("publicself", "probabilistic", "sis")
    assert "Heuristic" in attrs["likelihood"] and attrs["rationality"] == 1.0
    assert attrs["p_detect"] == 0.8 and attrs["q_away"] == 0.5 and list(attrs["prior"]) == [0.5, 0.5]
    settings = json.loads(attrs["engine_settings"])
    assert settings["particles"] == 100 and settings["draws"] == 50 and attrs["seed"] == 3
    assert attrs["episode_name"] == NAME and attrs["episode_seed"] == episode.seed
    assert attrs["episode_policy"] == "pi_a" and attrs["episode_type"] == "blind" and attrs["episode_target"] == "apple"


def test_az_summary_mean_is_the_probability_and_summary_adds_the_samplers_diagnostics(sis):
    idata = sis.to_inference_data()
    stats = _summary(idata, var_names=["p_intention"], kind="stats")
    np.testing.assert_array_equal(stats["mean"].to_numpy(), sis.p_intention.reshape(-1))
    np.testing.assert_array_equal(stats["hdi_3%"].to_numpy(), stats["mean"].to_numpy())  # one number, not a spread
    assert stats.index[0] == "p_intention[0, apple]" and stats.index[3] == "p_intention[1, pear]"
    full = _summary(idata)  # every posterior quantity; ArviZ's draw diagnostics have no draws to read
    assert full["r_hat"].isna().all() and full["ess_bulk"].isna().all()
    assert len(full) == sis.p_intention.size + sis.p_known.size + sis.p_kind_side.size
    table = sis.summary()
    assert list(table.index) == list(stats.index)
    np.testing.assert_array_equal(table["mean"].to_numpy(), stats["mean"].to_numpy())
    np.testing.assert_array_equal(table.loc[[f"p_intention[{t}, apple]" for t in sis.t], "mcse_mean"], sis.mc_se)
    np.testing.assert_array_equal(table.loc[[f"p_intention[{t}, pear]" for t in sis.t], "ess"], sis.ess)
    assert list(table.columns) == ["mean", "mcse_mean", "ess", "states", "resampled", "observed", "unresolved"]


def test_draws_are_a_separate_group_labelled_as_draws(sis, episode):
    idata = sis.to_inference_data()
    d = idata["posterior_draws"]
    T = len(sis)
    assert d["intention_draw"].shape == (1, 50, T, 2) and d["known_draw"].shape == (1, 50, T, len(sis.fruit_kinds))
    assert (d["intention_draw"].sum("intention") == 1).all()
    np.testing.assert_array_equal(d["intention_draw"].sel(intention="pear").values[0], sis.draws["intention"])
    np.testing.assert_array_equal(d["known_draw"].values[0], sis.draws["known"].astype(np.int8))
    assert "sample_stats.ess" in d.attrs["description"]
    assert "posterior_draws" not in sis.to_inference_data(draws=False).groups()
    none = inference.infer(episode, models.make("publicself", likelihood="heuristic"), inference.Enumeration(draws=0))
    assert "posterior_draws" not in none.to_inference_data().groups()


def test_netcdf_round_trip_keeps_every_group(sis, tmp_path):
    az = _az()
    idata = sis.to_inference_data()
    idata.to_netcdf(tmp_path / "p.nc")
    again = az.from_netcdf(tmp_path / "p.nc")
    assert set(again.groups()) == set(idata.groups())
    for g in idata.groups():
        for v in idata[g].data_vars:
            np.testing.assert_array_equal(again[g][v].values, idata[g][v].values)
    assert again.attrs["episode_name"] == NAME and list(again.posterior["intention"].values) == ["apple", "pear"]


def test_predictive_actions_are_a_hook_for_simulated_actions(sis):
    T = len(sis)
    with pytest.raises(InputError, match=r"predictive = True: the engines do not simulate"):
        sis.to_inference_data(predictive=True)
    with pytest.raises(InputError, match=r"predictive = 'shape \(4, 3\)'"):
        sis.to_inference_data(predictive=np.zeros((4, 3), dtype=int))
    with pytest.raises(InputError, match=r"predictive = 'values 0..5'"):
        sis.to_inference_data(predictive=np.arange(2 * T).reshape(2, T) % 6)
    with pytest.raises(InputError, match=r"predictive = 'dtype float64'"):
        sis.to_inference_data(predictive=np.zeros((2, T)))
    sim = np.random.default_rng(0).integers(0, 5, size=(7, T))
    pp = sis.to_inference_data(predictive=sim).posterior_predictive
    assert pp["action"].dims == ("chain", "draw", "step")
    np.testing.assert_array_equal(pp["action"].values[0], sim)
