"""Fitting settings by gradient through the enumerated program (:func:`ppl_publicself.models.fit`),
against the grid search it replaces and against the values synthetic episodes were made with."""

import json
import math
import warnings

import numpy as np
import pytest
import torch

from ppl_publicself import WorldConfig, models, random_scenario, rollout
from ppl_publicself.cli import main
from ppl_publicself.errors import InputError
from ppl_publicself.policies import BeliefActor, HeuristicLikelihood

CFG = WorldConfig.small()
H4 = HeuristicLikelihood(4.0)


def synthetic(n, start=0, **actor):
    """Heuristic-actor rollouts in the small world on scenario seeds ``start ..`` (target apple on
    even seeds, pear on odd), the actor made with ``actor`` (rationality, p_detect)."""
    out = []
    for seed in range(start, start + n):
        target = ("apple", "pear")[seed % 2]
        out.append(rollout(BeliefActor(H4, target, CFG, **actor), random_scenario(seed, CFG), CFG,
                           target=target, seed=seed))
    return out


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # torch's "tensor with requires_grad to a scalar"
        yield


def test_gradient_fit_agrees_with_the_grid_search():
    """On 4 episodes (rationality 2 in truth): the fit's log likelihood is at least that of every
    point of a grid around it, the grid's best point is within one spacing of it, and its
    standard error matches the profile's curvature to 5%."""
    eps = synthetic(4, rationality=2.0)
    spec = models.make("privateself", likelihood=H4)
    res = models.fit(spec, eps, "rationality")
    r = res.estimate["rationality"]
    assert res.converged and res.method == "ML" and res.n_episodes == 4
    grid = np.linspace(r - 0.3, r + 0.3, 7)
    prof = models.profile(spec, eps, "rationality", grid)
    assert res.log_likelihood >= prof.max() - 1e-9
    assert abs(grid[int(np.argmax(prof))] - r) <= 0.1 + 1e-12
    h = 0.05  # the likelihood is single precision: a smaller step differences its rounding
    near = models.profile(spec, eps, "rationality", [r - h, r, r + h])
    curvature = (near[0] - 2 * near[1] + near[2]) / h**2
    assert res.se["rationality"] == pytest.approx(1 / np.sqrt(-curvature), rel=0.05)
    assert float(models.log_likelihood(spec, eps, rationality=r)) == pytest.approx(res.log_likelihood, abs=1e-9)


@pytest.mark.slow
def test_a_map_fit_moves_towards_its_prior():
    eps = synthetic(3, rationality=2.0)
    spec = models.make("privateself", likelihood=H4)
    ml = models.fit(spec, eps, "rationality").estimate["rationality"]
    prior = torch.distributions.LogNormal(torch.tensor(0.0, dtype=torch.float64), 0.05)  # tight around 1
    mp = models.fit(spec, eps, "rationality", priors={"rationality": prior})
    assert mp.method == "MAP" and abs(mp.estimate["rationality"] - 1.0) < abs(ml - 1.0)


def test_bad_fit_requests_are_refused():
    eps = synthetic(1)
    det = models.make("btom", likelihood=H4)
    for kwargs, field in ((dict(learn="beta"), "learn"), (dict(learn=()), "learn"),
                          (dict(learn=("rationality", "rationality")), "learn"), (dict(learn="p_detect"), "learn"),
                          (dict(learn="rationality", priors={"q_away": None}), "priors")):
        with pytest.raises(InputError, match=f"^{field} = "):
            models.fit(det, eps, **kwargs)
    with pytest.raises(InputError, match="^episodes = "):
        models.fit(det, [], "rationality")


def _saved_episodes(tmp_path) -> list:
    """Two synthetic episodes (rationality 2) saved as JSON files for the command line."""
    paths = []
    for i, ep in enumerate(synthetic(2, rationality=2.0)):
        paths.append(tmp_path / f"e{i}.json")
        ep.save(paths[-1])
    return paths


def test_fit_command_writes_estimates_and_a_profile(tmp_path, capsys):
    paths = _saved_episodes(tmp_path)
    out = tmp_path / "fit.json"
    rc = main(["fit", *map(str, paths), "--model", "privateself", "--belief", "deterministic", "--learn", "rationality",
               "--grid", "1", "3", "5", "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    d = json.loads(out.read_text())
    assert d["n_episodes"] == 2 and d["se"]["rationality"] > 0 and len(d["profile"]["values"]) == 5
    assert max(d["profile"]["log_likelihood"]) <= d["log_likelihood"] + 1e-9
    assert "rationality = " in capsys.readouterr().out
    rc = main(["fit", str(paths[0]), "--learn", "rationality", "p_detect", "--grid", "0", "1", "3"])
    err = capsys.readouterr().err
    assert rc == 2 and "--grid" in err and len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_fit_recovers_the_rationality_episodes_were_made_with():
    """20 synthetic episodes made with rationality 2.0 (heuristic likelihood, beta 4): the fit is
    within 0.3 of it (and within 3 of its standard errors)."""
    res = models.fit(models.make("privateself", likelihood=H4), synthetic(20, rationality=2.0), "rationality")
    print(res)
    r, se = res.estimate["rationality"], res.se["rationality"]
    assert abs(r - 2.0) < 0.3 and abs(r - 2.0) < 3 * se


@pytest.mark.slow
def test_fit_recovers_the_p_detect_episodes_were_made_with():
    """40 synthetic episodes whose actor notices a fruit in view with chance 0.6 per step (the
    probabilistic model's story of the actor itself, PrivateSelf): the fit is within 0.1 of 0.6."""
    spec = models.make("privateself", belief="probabilistic", likelihood=H4)
    res = models.fit(spec, synthetic(40, p_detect=0.6), "p_detect")
    print(res)
    p, se = res.estimate["p_detect"], res.se["p_detect"]
    assert abs(p - 0.6) < 0.1 and abs(p - 0.6) < 3 * se


def test_fit_json_is_strict_where_a_profile_reaches_an_impossible_value(tmp_path, capsys):
    """Issue 24: ``fit.json`` held ``-Infinity`` (and ``NaN`` for a standard error at a bound);
    JSON has neither, so they are written ``null``."""
    paths = _saved_episodes(tmp_path)
    out = tmp_path / "fit.json"
    rc = main(["fit", *map(str, paths), "--model", "privateself", "--belief", "deterministic", "--learn", "p_apple",
               "--grid", "0", "1", "3", "--out", str(out)])
    assert rc == 0, capsys.readouterr().err

    def refuse(name):
        raise AssertionError(f"fit.json holds the non-JSON constant {name}")

    d = json.loads(out.read_text(), parse_constant=refuse)
    assert d["profile"]["values"] == [0.0, 0.5, 1.0]
    assert all(v is None or math.isfinite(v) for v in d["profile"]["log_likelihood"])


def test_learning_a_setting_the_likelihood_does_not_depend_on_is_one_line(tmp_path, capsys):
    """Found for issue 24: BToM's probabilistic beliefs on these small-world episodes never use
    ``q_away``, and Pyro's "ELBO is cannot be differentiated" came out as a traceback."""
    paths = _saved_episodes(tmp_path)
    rc = main(["fit", *map(str, paths), "--model", "btom", "--belief", "probabilistic", "--learn", "q_away"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "does not depend on q_away" in err, err
