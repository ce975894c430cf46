"""The food-truck world (Baker et al. 2017) against the original's files under ../shared/data/baker2017.

The data are not shipped with the package; these tests read the copy beside the repository and
are skipped only where that copy is absent (CI has it)."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np
import pytest

from ppl_publicself.errors import InputError
from ppl_publicself.worlds.foodtrucks.infer import infer_scenario, sweep
from ppl_publicself.worlds.foodtrucks.model import make_foodtrucks
from ppl_publicself.worlds.foodtrucks.planning import BeliefGrid, PlannerSettings, brute_force_q, solve
from ppl_publicself.worlds.foodtrucks import Campus, World, load, observation_table

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "baker2017"
needs_data = pytest.mark.skipif(not (DATA / "stimuli.mat").is_file() and os.environ.get("CI", "") in ("", "local"),
                                reason=f"Baker's data not found at {DATA}: git clone https://github.com/clbaker/BToM "
                                "and put its .mat files there (they have no licence and are not shipped)")


@pytest.fixture(scope="module")
def data():
    return load(DATA)


@needs_data
def test_isovist_matches_the_original_observation_distributions(data):
    orig = data.observation_distribution()
    for m, campus in enumerate(data.campuses):
        ok = campus.open_cells()
        mine = observation_table(campus)
        assert np.abs(mine[:, ok] - orig[m][:, ok]).max() < 1e-12
        assert set(np.round(mine[:, ok, 3].ravel(), 6)) >= {0.0, 1.0}  # both seen and unseen cells exist


def _tiny_campus() -> Campus:
    worlds = tuple(World(4, 2, ((2, 1, 1, 1),), trucks) for trucks in
                   (((1, 1), (4, 1), None), ((1, 1), None, (4, 1)), ((1, 1), None, None)))
    return Campus(worlds)


def test_value_iteration_equals_brute_force_recursion_on_a_tiny_map():
    campus = _tiny_campus()
    st = PlannerSettings(grid=2, iterations=4, discount=0.9, utilities=(0.0, 10.0))
    sol = solve(campus, st)
    rng = np.random.default_rng(0)
    for g in rng.choice(len(sol.desires), 4, replace=False):
        for i in range(len(sol.grid)):
            for c in np.flatnonzero(campus.open_cells()[:-1]):
                bf = brute_force_q(campus, st, sol.desires[g], sol.grid.points[i], int(c))
                assert np.allclose(sol.Q[g, i, c], bf, atol=1e-10), (g, i, c)


def test_belief_grid_interpolation_is_exact_at_corners_and_a_convex_mix_elsewhere():
    grid = BeliefGrid(3, 6)
    assert len(grid) == 28
    assert np.allclose(grid.weights(grid.points), np.eye(28))
    b = np.random.default_rng(1).dirichlet(np.ones(3), size=50)
    W = grid.weights(b)
    assert np.all(W >= 0) and np.allclose(W.sum(1), 1)
    assert np.allclose(W @ grid.points, b)  # barycentric: the corners' mix is the belief
    assert (W > 0).sum(1).max() <= 3


@needs_data
@pytest.mark.parametrize("number", [1, 3, 9, 33, 58])
def test_btom_desire_and_belief_match_bakers_predictions(data, number):
    bk = data.baker_predictions("btom")
    sc = data.scenario(number)
    for k, beta in ((4, 2.5), (0, 0.5), (19, 10.0)):
        post = infer_scenario(make_foodtrucks("btom", beta), sc)
        assert np.abs(post.final["desire"] - bk["desire"][k, number - 1]).max() < 1e-5
        assert np.abs(post.final["belief"] - bk["belief"][k, number - 1]).max() < 1e-5


@needs_data
@pytest.mark.parametrize("model", ["truebelief", "nocost"])
def test_alternatives_match_bakers_predictions(data, model):
    bk = data.baker_predictions(model)
    scen = [data.scenario(n) for n in (2, 17, 40, 61)]
    r = sweep(make_foodtrucks(model), scen, [2.5, 7.0], progress=False)
    for i, k in enumerate((4, 13)):
        for j, sc in enumerate(scen):
            assert np.abs(r["desire"][i, j] - bk["desire"][k, sc.number - 1]).max() < 1e-5
            assert np.abs(r["belief"][i, j] - bk["belief"][k, sc.number - 1]).max() < 1e-5


@needs_data
def test_the_pyro_program_gives_the_forward_algorithms_evidence_and_marginals(data):
    import pyro
    import torch
    from pyro.infer import TraceEnum_ELBO, infer_discrete

    sc = data.scenario(76)  # a short path (3 cells)
    spec = make_foodtrucks("btom", 2.5)
    m = spec.condition(sc)
    post = infer_scenario(spec, sc, model=m)
    prog = m.program()
    elbo = TraceEnum_ELBO(max_plate_nesting=0)
    log_z = -elbo.loss(prog, lambda: None)
    assert log_z == pytest.approx(post.log_evidence[-1], abs=1e-9)
    # the posterior of a few desires: the program with the desire fixed, against the forward algorithm
    pd = post.p_desire[-1]
    for g in (int(np.argmax(pd)), int(np.argmin(pd)), 100):
        fixed = pyro.poutine.condition(prog, data={"desire": torch.tensor(g)})
        log_joint = -elbo.loss(fixed, lambda: None)
        assert np.exp(log_joint - log_z) == pytest.approx(pd[g], rel=1e-8)
    # infer_discrete's most probable desire is the forward algorithm's
    tr = pyro.poutine.trace(infer_discrete(prog, first_available_dim=-1, temperature=0)).get_trace()
    assert pd[int(tr.nodes["desire"]["value"])] == pytest.approx(pd.max(), rel=1e-9)
    tr = pyro.poutine.trace(prog).get_trace()
    assert {"desire", "belief_0", "action_0", "position_1", "sight_1", "belief_1"} <= set(tr.nodes)


@needs_data
def test_steps_use_nothing_after_them(data):
    """Causality: the row for step t equals the last row on the path cut after t."""
    sc = data.scenario(8)
    spec = make_foodtrucks("btom", 2.0)
    full = infer_scenario(spec, sc)
    for t in (0, 3, 9, len(sc.path) - 2):
        cut = infer_scenario(spec, dataclasses.replace(sc, path=sc.path[: t + 1]))
        assert np.allclose(cut.desire[-1], full.desire[t], atol=1e-12)
        assert np.allclose(cut.p_desire[-1], full.p_desire[t], atol=1e-12)
        assert cut.log_evidence[-1] == pytest.approx(full.log_evidence[t], abs=1e-9)


def _hmm_reference(m, beta: float) -> dict:
    """The posterior by plain matrix products on the model's HMM tables (``m.tables``, sight,
    action and observed move summed out): the joint of (desire, initial belief, current belief),
    step by step. Written here, independently of the engines, as the oracle they are held to."""
    tab = m.tables(beta)
    G, Z0 = len(tab["prior_desire"]), len(tab["init"])
    joint = np.zeros((G, Z0, Z0))
    joint[:, np.arange(Z0), np.arange(Z0)] = tab["prior_desire"][:, None] * tab["init"][None, :]
    out = {"desire": [], "belief": [], "p_desire": [], "log_evidence": []}
    log_c = 0.0
    for t in range(len(tab["M"]) + 1):
        if t > 0:
            joint = joint @ tab["M"][t - 1]
        s = joint.sum()
        joint, log_c = joint / s, log_c + np.log(s)
        pg = joint.sum((1, 2))
        out["p_desire"].append(pg)
        out["desire"].append(pg @ m.solution.ranks.astype(float))
        out["belief"].append(joint.sum((0, 2)) @ m.beliefs[0])
        out["log_evidence"].append(log_c)
    return {k: np.array(v) for k, v in out.items()}


def _cases(n: int, seed: int):
    rng = np.random.default_rng(seed)
    from ppl_publicself.worlds.foodtrucks.data import BETAS

    return [(int(rng.integers(1, 79)), float(rng.choice(BETAS)), str(rng.choice(["btom", "truebelief", "nocost"])))
            for _ in range(n)]


def _check_against_tables(data, number: int, beta: float, model: str) -> float:
    from ppl_publicself.inference import Enumeration

    sc = data.scenario(number)
    m = make_foodtrucks(model).condition(sc)
    post = Enumeration(draws=0).run(m.at(beta))
    ref = _hmm_reference(m, beta)
    err = max(float(np.abs(getattr(post, k) - ref[k]).max()) for k in ref)
    assert err < 1e-12, (number, beta, model, err)
    return err


@needs_data
@pytest.mark.parametrize("case", _cases(8, seed=20261220))
def test_shared_enumeration_equals_the_hmm_on_its_tables(data, case):
    """The shared engine runs the food-truck program (action, move, sight and belief update as
    Pyro sites) and agrees to 1e-12 with matrix products on the model's tables, on scenarios,
    rationalities and models drawn at random (seeded)."""
    _check_against_tables(data, *case)


@needs_data
@pytest.mark.slow
def test_shared_enumeration_equals_the_hmm_on_every_scenario_and_beta(data):
    from ppl_publicself.worlds.foodtrucks.data import BETAS

    for number in range(1, 79):
        for beta in BETAS:
            _check_against_tables(data, number, beta, "btom")


@needs_data
def test_publicself_equals_btom_when_the_observer_sees_everything(data):
    """An identity here, not evidence: what the observer knows beyond the student (the far spot)
    matters to the inference only through sights the student had too."""
    scen = [data.scenario(n) for n in (3, 14, 44, 70)]
    a = sweep(make_foodtrucks("publicself"), scen, [1.0, 5.0], progress=False)
    b = sweep(make_foodtrucks("btom"), scen, [1.0, 5.0], progress=False)
    assert np.abs(a["desire"] - b["desire"]).max() < 1e-9
    assert np.abs(a["belief"] - b["belief"]).max() < 1e-9


@needs_data
def test_original_protocol_on_bakers_shipped_predictions_gives_the_papers_figures(data):
    from ppl_publicself.worlds.foodtrucks.paper import protocol
    from ppl_publicself.worlds.foodtrucks.data import EXCLUDED

    human = data.human()
    include = np.array([i for i in range(78) if i + 1 not in EXCLUDED])
    res = protocol(data.baker_predictions("btom"), human, include)
    assert res["beta"] == 2.5
    assert round(res["r_desire"], 2) == 0.91 and round(res["r_belief"], 2) == 0.78


def test_a_missing_data_path_names_the_field_and_the_fix(tmp_path):
    with pytest.raises(InputError, match=r"--data .*no such folder.*clbaker/BToM"):
        load(tmp_path / "nowhere")
    with pytest.raises(InputError, match="holds no stimuli.mat"):
        load(tmp_path)


def test_a_malformed_file_is_named(tmp_path):
    (tmp_path / "stimuli.mat").write_bytes(b"not a MATLAB file")
    with pytest.raises(InputError, match=r"stimuli.mat.*not a readable MATLAB file"):
        load(tmp_path).scenarios


@needs_data
def test_a_file_without_its_variables_is_named(tmp_path, data):
    import scipy.io as sio

    (tmp_path / "stimuli.mat").symlink_to(DATA / "stimuli.mat")
    sio.savemat(tmp_path / "human_data.mat", {"something_else": np.zeros(3)})
    with pytest.raises(InputError, match=r"human_data.mat.*no variable 'des_inf_mean'"):
        load(tmp_path).human()


@needs_data
def test_cli_writes_predictions_and_the_comparison(tmp_path, data):
    import csv

    from ppl_publicself.worlds.foodtrucks.paper import run_foodtrucks

    res = run_foodtrucks(DATA, tmp_path / "ft", models=("btom",), betas=(2.0, 2.5), splits=20, progress=False)
    with open(tmp_path / "ft" / "predictions.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 1 * 78 * 6 * 2
    assert rows[0].keys() == {"model", "scenario", "quantity", "option", "beta", "value"}
    assert {r["option"] for r in rows if r["quantity"] == "belief"} == {"L", "M", "nothing"}
    assert {int(r["scenario"]) for r in rows} == set(range(1, 79))
    mine = next(m for m in res["models"] if m["source"] == "this package")
    assert mine["original"]["beta"] == 2.5 and mine["original"]["r_desire"] > 0.9
    assert max(a["max_abs_diff"] for a in res["agreement"]) < 1e-5
    assert (tmp_path / "ft" / "scatter.png").stat().st_size > 10_000
    import json

    def refuse(name):
        raise AssertionError(f"comparison.json holds the non-JSON constant {name}")

    # issue 24: the motion heuristic has no beta; it was written as a bare NaN, and is null now
    saved = json.loads((tmp_path / "ft" / "comparison.json").read_text(), parse_constant=refuse)
    heuristic = next(m for m in saved["models"] if m["model"] == "motionheuristic")
    assert heuristic["original"]["beta"] is None and heuristic["cv"]["beta_mean"] is None


def test_cli_refuses_a_missing_data_path(tmp_path, capsys):
    from ppl_publicself.cli import main

    assert main(["foodtrucks", "--data", str(tmp_path / "nope"), "--out", str(tmp_path / "o")]) == 2
    assert "--data" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


# ---------------------------------------------------------------------- issue 24: corrupted copies of the files
def _copy(tmp_path):
    import shutil

    folder = tmp_path / "baker"
    shutil.copytree(DATA, folder)
    return folder


def _rewrite(folder, name, change):
    """Load ``name`` as scipy.io writes it back, ``change(variables)`` it, and save it again."""
    import scipy.io as sio

    d = {k: v for k, v in sio.loadmat(folder / name).items() if not k.startswith("__")}
    change(d)
    sio.savemat(folder / name, d)


def _scenario_field(d, field, value, i=0):
    d["scenario"][0, i][field][0, 0] = value


def _world_field(d, field, value):
    d["worlds"][0, 0][0, 0][field][0, 0] = value


def _string_into(d, key):
    d[key] = np.array(["not a number"] * 3, dtype=object)


CORRUPT = [
    ("human_data.mat", lambda d: _string_into(d, "des_inf_mean"), "des_inf_mean holds"),
    ("human_data.mat", lambda d: d.update(bel_inf_mean_norm=np.full((3, 78), np.nan)), "NaN"),
    ("human_data.mat", lambda d: d.update(des_inf=np.zeros((3, 78))), "des_inf has shape"),
    ("stimuli.mat", lambda d: _scenario_field(d, "condition", np.array([[np.nan, 1, 1]])), "condition holds NaN"),
    ("stimuli.mat", lambda d: _scenario_field(d, "condition", np.array([["a", "b"]])), "condition holds"),
    ("stimuli.mat", lambda d: _scenario_field(d, "finished", np.array(["yes"])), "finished = "),
    ("stimuli.mat", lambda d: _scenario_field(d, "irrational", np.array([[7]])), "irrational = [7]"),
    ("stimuli.mat", lambda d: _scenario_field(d, "path", np.array([[1.5, 2.5]])), "not whole"),
    ("stimuli.mat", lambda d: _world_field(d, "obst_pose", np.array([[2, 3, 4]])), "obst_pose (3 numbers)"),
    ("stimuli.mat", lambda d: _world_field(d, "graph_sz", np.array([[np.inf, 5]])), "graph_sz holds NaN"),
    ("btom_results_complete.mat", lambda d: d.update(desire_model=np.zeros((3, 5))), "desire_model has shape"),
    ("btom_results_complete.mat", lambda d: d.update(belief_model=np.zeros((3, 78, 7))), "belief_model has shape"),
    ("btom_results_complete.mat", lambda d: d["desire_model"].__setitem__((0, 0, 0), np.nan), "desire_model holds NaN"),
    ("nocost_results_complete.mat", lambda d: _string_into(d, "beta_score_values"), "beta_score_values holds"),
]


@needs_data
@pytest.mark.parametrize("name, change, words", CORRUPT, ids=[w for _, _, w in CORRUPT])
def test_cli_refuses_a_corrupted_copy_in_one_line_before_the_sweep(tmp_path, capsys, monkeypatch, name, change, words):
    """Issue 24: these were tracebacks (or ran on: ``finished='yes'``, NaN predictions giving
    r = nan); every one is now exit 2 with one line naming the file, before the long sweep."""
    from ppl_publicself.cli import main
    from ppl_publicself.worlds.foodtrucks import paper

    monkeypatch.setattr(paper, "predict_all", lambda *a, **k: pytest.fail("the sweep ran on a corrupted copy"))
    folder = _copy(tmp_path)
    _rewrite(folder, name, change)
    rc = main(["foodtrucks", "--data", str(folder), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2 and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert words in err and name in err, (words, err)
    assert not (tmp_path / "out").exists()


@needs_data
def test_an_unchanged_rewritten_copy_still_loads(tmp_path):
    """The corruption helper itself changes nothing when it changes nothing."""
    folder = _copy(tmp_path)
    for name in ("stimuli.mat", "human_data.mat", "btom_results_complete.mat"):
        _rewrite(folder, name, lambda d: None)
    data = load(folder)
    assert len(data.scenarios) == 78 and data.human()["desire"].shape == (78, 3)
    assert data.baker_predictions("btom")["desire"].shape == (20, 78, 3)
    assert data.scenarios == load(DATA).scenarios or [s.path for s in data.scenarios] == [s.path for s in load(DATA).scenarios]


@needs_data
def test_the_sweep_on_local_workers_gives_the_same_numbers(data):
    """One task per (model, scenario) on a local Dask cluster: the same arrays, bit for bit."""
    from ppl_publicself.parallel import cluster_client
    from ppl_publicself.worlds.foodtrucks.paper import predict_all

    sc = data.scenarios[:6]
    here = predict_all(data, ("btom", "publicself"), (1.0, 4.0), scenarios=sc, progress=False)
    with cluster_client(workers=2, quiet=True) as client:
        far = predict_all(data, ("btom", "publicself"), (1.0, 4.0), scenarios=sc, progress=False, client=client)
    for m in here:
        for k in ("desire", "belief", "betas"):
            np.testing.assert_array_equal(here[m][k], far[m][k])
        assert here[m]["desire"].shape == (2, 6, 3)
