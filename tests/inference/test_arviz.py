"""The ArviZ export: equal-weight draws in ``posterior`` for ArviZ's tools, the exact probabilities
in ``probabilities``, the sampler's own diagnostics, the data and the attributes."""

import json
import warnings

import numpy as np
import pytest

from ppl_publicself import InputError, __version__, inference, models
from ppl_publicself.paper.episodes import shipped_episode
from ppl_publicself.policies import HeuristicLikelihood

from _episodes import seeded_episodes

NAME = "blind_pi_a"  # the observer loses sight of the actor: steps it does not see


def _az():
    with warnings.catch_warnings():  # ArviZ 0.23 announces its 1.0 refactor on import
        warnings.simplefilter("ignore", FutureWarning)
        import arviz as az
    return az


@pytest.fixture(scope="module")
def episode():
    return shipped_episode(NAME)


@pytest.fixture(scope="module")
def sis(episode):
    spec = models.make("publicself", belief="probabilistic", likelihood="heuristic")
    return inference.infer(episode, spec, inference.SIS(exact_states=0, particles=100, max_particles=100, seed=3, draws=50))


@pytest.fixture(scope="module")
def exact(episode):
    return inference.infer(episode, models.make("publicself", likelihood="heuristic"), inference.Enumeration())


def test_probabilities_are_kept_bit_for_bit_on_labelled_coordinates(sis):
    idata = sis.to_inference_data()
    prob = idata.probabilities
    T = len(sis)
    assert prob["p_intention"].dims == ("chain", "step", "intention")
    assert prob["p_intention"].shape == (1, T, 2)
    assert list(prob["intention"].values) == ["apple", "pear"]
    np.testing.assert_array_equal(prob["step"].values, np.arange(T))
    np.testing.assert_array_equal(prob["p_intention"].values[0], sis.p_intention)  # bit for bit
    np.testing.assert_array_equal(prob["p_intention"].sel(intention="apple").values[0], sis.p_apple)
    assert list(prob["fruit"].values) == [f"{f}_{k}" for f, k in enumerate(sis.fruit_kinds)]
    assert prob["p_known"].dims == ("chain", "step", "fruit")
    np.testing.assert_array_equal(prob["p_known"].values[0], sis.p_known)
    assert prob["p_kind_side"].dims == ("chain", "step", "kind", "side")
    assert list(prob["side"].values) == ["left", "right"]
    np.testing.assert_array_equal(prob["p_kind_side"].values[0], sis.p_kind_side)
    assert "description" in prob["p_intention"].attrs
    assert "p_intention" not in idata.posterior  # the posterior is a sample, the probabilities are not


def test_posterior_holds_the_equal_weight_draws(sis, episode):
    idata = sis.to_inference_data()
    post = idata.posterior
    T, F = len(sis), len(sis.fruit_kinds)
    assert set(post.data_vars) == {"apple", "known"}
    assert post["apple"].dims == ("chain", "draw", "step") and post["apple"].shape == (1, 50, T)
    assert post["known"].dims == ("chain", "draw", "step", "fruit") and post["known"].shape == (1, 50, T, F)
    np.testing.assert_array_equal(post["apple"].values[0], sis.draws["intention"] == 0)
    np.testing.assert_array_equal(post["known"].values[0], sis.draws["known"])
    assert set(np.unique(post["apple"].values)) <= {0, 1} and set(np.unique(post["known"].values)) <= {0, 1}
    assert "sample_stats.ess" in post.attrs["description"]
    assert "posterior" not in sis.to_inference_data(draws=False).groups()
    none = inference.infer(episode, models.make("publicself", likelihood="heuristic"), inference.Enumeration(draws=0))
    idata = none.to_inference_data()
    assert "posterior" not in idata.groups() and "probabilities" in idata.groups()


def test_the_draws_follow_the_probabilities(episode):
    """At each step the mean of the ``apple`` draws is within 4 binomial standard errors of
    P(apple) (exactly equal where P(apple) is 0 or 1), and so is that of ``known``."""
    D = 400
    for spec, engine in ((models.make("btom", belief="probabilistic", likelihood="heuristic"),
                          inference.Enumeration(draws=D, seed=1)),
                         (models.make("publicself", belief="probabilistic", likelihood="heuristic"),
                          inference.SIS(exact_states=0, particles=100, max_particles=100, seed=2, draws=D))):
        post = inference.infer(episode, spec, engine)
        idata = post.to_inference_data()
        for name, p in (("apple", post.p_apple), ("known", post.p_known)):
            mean = idata.posterior[name].mean("draw").values[0]
            tol = 4 * np.sqrt(p * (1 - p) / D) + 1e-12
            assert (np.abs(mean - p) <= tol).all(), (name, engine, np.abs(mean - p) / tol)
        assert (post.p_known > 0).any() and ((post.p_apple > 0.01) & (post.p_apple < 0.99)).all()


def test_sample_stats_are_the_samplers_own_ess_and_monte_carlo_error(sis):
    stats = sis.to_inference_data().sample_stats
    assert stats["ess"].dims == ("chain", "step")
    np.testing.assert_array_equal(stats["ess"].values[0], sis.ess)
    np.testing.assert_array_equal(stats["mc_se"].values[0], sis.mc_se)
    assert (sis.mc_se > 0).any() and (sis.ess < 100).any()  # an approximate run: there is something to report
    np.testing.assert_array_equal(stats["log_evidence"].values[0], sis.log_evidence)
    np.testing.assert_allclose(np.cumsum(stats["log_evidence_increment"].values[0]), sis.log_evidence,
                               rtol=0, atol=1e-9)
    np.testing.assert_array_equal(stats["states"].values[0], sis.n_states)
    np.testing.assert_array_equal(stats["resampled"].values[0], sis.meta["resampled"])
    np.testing.assert_array_equal(stats["unresolved"].values[0], sis.unresolved_steps)


def test_exact_export_has_zero_standard_error_and_no_sample_size(exact):
    idata = exact.to_inference_data()
    assert (idata.sample_stats["mc_se"].values == 0).all()
    assert np.isnan(idata.sample_stats["ess"].values).all()
    assert not idata.sample_stats["resampled"].values.any()
    np.testing.assert_array_equal(idata.probabilities["p_intention"].values[0], exact.p_intention)
    table = exact.summary()
    assert (table["mcse_mean"] == 0).all() and table["ess"].isna().all()


def test_observed_data_are_the_actions_the_subject_saw_at_the_steps_it_saw(sis, episode):
    idata = sis.to_inference_data()
    obs = idata.observed_data
    seen = sis.action_observed.astype(bool)
    assert not seen.all() and seen.any()
    assert obs["action"].dims == ("observed_step",) and list(obs.data_vars) == ["action"]
    np.testing.assert_array_equal(obs["observed_step"].values, np.flatnonzero(seen))
    np.testing.assert_array_equal(obs["action"].values, np.asarray(episode.actions)[seen])
    assert (obs["action"].values >= 0).all()  # no sentinel for the steps it did not see
    const = idata.constant_data
    np.testing.assert_array_equal(const["action_observed"].values, seen)
    np.testing.assert_array_equal(const["witnessed"].values, sis.witnessed.astype(bool))


def test_attrs_name_the_model_the_engine_and_the_episode(sis, episode):
    idata = sis.to_inference_data()
    attrs = idata.attrs
    assert attrs["inference_library"] == "ppl_publicself" and attrs["inference_library_version"] == __version__
    assert (attrs["perspective"], attrs["belief"], attrs["engine"]) == ("publicself", "probabilistic", "sis")
    assert "Heuristic" in attrs["likelihood"] and attrs["rationality"] == 1.0
    assert attrs["p_detect"] == 0.8 and attrs["q_away"] == 0.5 and list(attrs["prior"]) == [0.5, 0.5]
    settings = json.loads(attrs["engine_settings"])
    assert settings["particles"] == 100 and settings["draws"] == 50 and attrs["seed"] == 3
    assert attrs["episode_name"] == NAME and attrs["episode_seed"] == episode.seed
    assert attrs["episode_policy"] == "pi_a" and attrs["episode_type"] == "blind" and attrs["episode_target"] == "apple"
    for g in idata.groups():
        assert idata[g].attrs["episode_name"] == NAME and "description" in idata[g].attrs


def test_az_summary_reads_the_draws_and_summary_adds_the_samplers_diagnostics(sis):
    az = _az()
    idata = sis.to_inference_data()
    with warnings.catch_warnings():  # numpy on a quantity whose 50 draws all agree (see to_inference_data)
        warnings.simplefilter("ignore", RuntimeWarning)
        full = az.summary(idata, round_to="none")
    T, F = len(sis), len(sis.fruit_kinds)
    assert len(full) == T + T * F and full.index[0] == "apple[0]" and full.index[T] == "known[0, 0_apple]"
    apple = full.loc[[f"apple[{t}]" for t in sis.t]]
    np.testing.assert_allclose(apple["mean"].to_numpy(), (sis.draws["intention"] == 0).mean(0), rtol=0, atol=1e-12)
    assert (apple["sd"] > 0).all() and (apple["hdi_97%"] > apple["hdi_3%"]).all()  # a spread, an interval
    table = sis.summary()
    assert list(table.index)[:4] == ["p_intention[0, apple]", "p_intention[0, pear]", "p_intention[1, apple]",
                                     "p_intention[1, pear]"]
    np.testing.assert_array_equal(table["mean"].to_numpy(), sis.p_intention.reshape(-1))
    np.testing.assert_array_equal(table.loc[[f"p_intention[{t}, apple]" for t in sis.t], "mcse_mean"], sis.mc_se)
    np.testing.assert_array_equal(table.loc[[f"p_intention[{t}, pear]" for t in sis.t], "ess"], sis.ess)
    assert list(table.columns) == ["mean", "mcse_mean", "ess", "states", "resampled", "observed", "unresolved"]


def test_netcdf_round_trip_keeps_every_group(sis, tmp_path):
    az = _az()
    idata = sis.to_inference_data(predictive=np.zeros((3, len(sis)), dtype=np.int64))
    idata.to_netcdf(tmp_path / "p.nc")
    again = az.from_netcdf(tmp_path / "p.nc")
    assert set(again.groups()) == set(idata.groups()) >= {"posterior", "probabilities", "sample_stats",
                                                          "observed_data", "constant_data", "posterior_predictive"}
    for g in idata.groups():
        for v in idata[g].data_vars:
            np.testing.assert_array_equal(again[g][v].values, idata[g][v].values)
    assert again.attrs["episode_name"] == NAME and list(again.probabilities["intention"].values) == ["apple", "pear"]


def test_predictive_actions_are_kept_at_the_observed_steps(sis):
    T = len(sis)
    seen = sis.action_observed.astype(bool)
    n = int(seen.sum())
    with pytest.raises(InputError, match=r"predictive = True: the engines do not simulate"):
        sis.to_inference_data(predictive=True)
    with pytest.raises(InputError, match=r"predictive = 'shape \(4, 3\)'"):
        sis.to_inference_data(predictive=np.zeros((4, 3), dtype=int))
    with pytest.raises(InputError, match=r"predictive = 'values 0..5'"):
        sis.to_inference_data(predictive=np.arange(2 * T).reshape(2, T) % 6)
    with pytest.raises(InputError, match=r"predictive = 'dtype float64'"):
        sis.to_inference_data(predictive=np.zeros((2, T)))
    hole = np.zeros((2, T), dtype=int)
    hole[1, np.flatnonzero(seen)[1]] = -1
    with pytest.raises(InputError, match=rf"predictive = '-1 at step {np.flatnonzero(seen)[1]}'"):
        sis.to_inference_data(predictive=hole)
    sim = np.random.default_rng(0).integers(0, 5, size=(7, T))
    sim[:, ~seen] = -1
    pp = sis.to_inference_data(predictive=sim).posterior_predictive
    assert pp["action"].dims == ("chain", "draw", "observed_step")
    np.testing.assert_array_equal(pp["action"].values[0], sim[:, seen])
    np.testing.assert_array_equal(pp["observed_step"].values, np.flatnonzero(seen))
    short = sis.to_inference_data(predictive=sim[None, :, seen]).posterior_predictive  # (chains, draws, n)
    np.testing.assert_array_equal(short["action"].values, pp["action"].values)
    assert n < T


def test_sis_chains_from_different_seeds_stack_as_chains(episode):
    spec = models.make("publicself", belief="probabilistic", likelihood="heuristic")
    posts = inference.infer_chains(episode, spec, inference.SIS(exact_states=0, particles=100, max_particles=100, seed=3, draws=50),
                                   chains=3)
    assert [p.meta["settings"]["seed"] for p in posts] == [3, 4, 5]
    idata = inference.chains_to_inference_data(posts)
    T = len(episode)
    assert idata.posterior["apple"].shape == (3, 50, T) and idata.probabilities["p_intention"].shape == (3, T, 2)
    assert idata.attrs["chains"] == 3 and list(idata.attrs["chain_seeds"]) == [3, 4, 5]
    for c, p in enumerate(posts):
        np.testing.assert_array_equal(idata.probabilities["p_intention"].values[c], p.p_intention)
        np.testing.assert_array_equal(idata.posterior["apple"].values[c], p.draws["intention"] == 0)
        np.testing.assert_array_equal(idata.sample_stats["ess"].values[c], p.ess)
    for a in range(3):  # independent runs: neither the estimates nor the draws coincide
        for b in range(a):
            assert not np.array_equal(posts[a].p_intention, posts[b].p_intention)
            assert not np.array_equal(idata.posterior["apple"].values[a], idata.posterior["apple"].values[b])
    same = posts[0].to_inference_data(chains=posts[1:])
    np.testing.assert_array_equal(same.posterior["known"].values, idata.posterior["known"].values)
    with pytest.raises(InputError, match=r"^chains\[1\]"):
        inference.chains_to_inference_data([posts[0], inference.infer(episode.prefix(5), spec, inference.SIS(exact_states=0, 
            particles=100, max_particles=100, draws=50))])
    with pytest.raises(InputError, match="^chains = "):
        posts[0].to_inference_data(chains=[inference.infer(episode, spec, inference.SIS(exact_states=0, 
            particles=100, max_particles=100, draws=10))])
    with pytest.raises(InputError, match="^chains = 0"):
        inference.infer_chains(episode, spec, inference.SIS(exact_states=0), chains=0)


def test_arviz_tools_run_on_the_export_without_a_warning():
    """``az.summary``, ``az.plot_forest``, ``az.plot_posterior`` and ``az.plot_ppc`` on a small
    posterior with its posterior-predictive actions, every warning an error; one chain and
    several. A small-world episode whose every probability lies strictly in (0, 1), so that every
    quantity's draws vary (ArviZ's summary warns on a quantity whose draws all agree), with few
    enough quantities (27) for ``plot_posterior``'s default of 40 subplots."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import MatplotlibDeprecationWarning

    az = _az()
    ep = seeded_episodes("small", 5)[4]
    spec = models.make("publicself", belief="probabilistic", likelihood=HeuristicLikelihood(2.0))
    engine = inference.SIS(exact_states=0, particles=100, max_particles=100, seed=0, draws=200)
    posts = inference.infer_chains(ep, spec, engine, chains=2)
    _, predictive = models.predictive_actions(spec, ep, num_samples=100, seed=0)
    one = posts[0].to_inference_data(predictive=predictive)
    two = inference.chains_to_inference_data(posts, predictive=predictive)
    assert len(one.posterior.data_vars) and one.posterior["apple"].size // 200 + one.posterior["known"].size // 200 <= 40
    for idata in (one, two):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            # ArviZ 0.23's own plotting code calls matplotlib's normalize_kwargs with a dict, deprecated in
            # matplotlib 3.11 whatever the data: that one deprecation, and nothing else, is let through
            warnings.filterwarnings("ignore", message="Passing a dict or None as alias_mapping",
                                    category=MatplotlibDeprecationWarning)
            table = az.summary(idata)
            az.plot_forest(idata)
            plt.close("all")
            az.plot_posterior(idata)
            plt.close("all")
            az.plot_ppc(idata)
            plt.close("all")
        assert (table["sd"] > 0).all() and (table["hdi_97%"] >= table["hdi_3%"]).all()
        assert (table.loc[[f"apple[{t}]" for t in range(len(ep))], "hdi_97%"] > 0).all()
    assert np.isfinite(table["r_hat"]).all()  # two chains: ArviZ's r_hat has something to compare
