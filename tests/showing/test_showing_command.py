"""``publicself showing`` end to end on the real data, reduced (2 teachers per condition, a
3-move search), and its refusals of a bad ``--data``."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

import ppl_publicself.cli as cli
from ppl_publicself.worlds.showing import load, naive_posterior
from ppl_publicself.worlds.showing.fit import BETAS, grid_fit, held_out, score_demos
from ppl_publicself.worlds.showing.showing import ShowingSettings
from ppl_publicself.worlds.showing.study import FILES, _auc, select_demos

from .test_showing import DATA, needs_data

N_TEACHERS = 2  # per condition


def _strict(text: str):
    def refuse(c):
        raise ValueError(f"non-strict JSON constant {c}")
    return json.loads(text, parse_constant=refuse)


def _rows(path):
    with open(path, newline="") as fh:
        r = csv.DictReader(fh)
        return r.fieldnames, list(r)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("showing") / "out"
    code = cli.main(["showing", "--data", str(DATA), "--out", str(out), "--participants", str(N_TEACHERS),
                     "--horizon", "3", "--simulated", "2"])
    return code, out


@needs_data
def test_the_command_writes_every_file_with_its_columns_and_rows(run):
    code, out = run
    assert code == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(FILES)
    n_demos = 2 * N_TEACHERS * 8
    cols, rows = _rows(out / "demonstrations.csv")
    assert cols == ["participant", "cond", "rf", "model", "loglik", "n_actions"]
    assert len(rows) == 2 * n_demos
    assert {r["model"] for r in rows} == {"doing", "showing"} and {r["cond"] for r in rows} == {"do", "show"}
    assert all(float(r["loglik"]) <= 0 and int(r["n_actions"]) >= 5 for r in rows)
    cols, rows = _rows(out / "judgments.csv")
    assert cols == ["teacher_id", "rf", "color", "model", "p_safe"]
    assert len(rows) == n_demos * 3 * 2
    assert {r["color"] for r in rows} == {"orange", "purple", "blue"}
    assert {r["model"] for r in rows} == {"naive", "sophisticated"}
    assert all(r["teacher_id"].startswith("s_") and 0 <= float(r["p_safe"]) <= 1 for r in rows)
    s = _strict((out / "summary.json").read_text())
    assert s["n_demonstrations"] == n_demos and s["n_participants"] == 2 * N_TEACHERS
    assert set(s["observers"]["accuracy"]) == {"doing/doing", "doing/showing", "showing/doing", "showing/showing"}
    assert 0 <= s["demonstrators"]["auc_llr_show_vs_do"] <= 1
    ctl = s["demonstrators"]["discount_control"]
    assert ctl["discount"] == 0.9 and set(ctl["nll_per_demonstration"]) == {"do", "show"}
    assert 0 <= ctl["auc_llr_show_vs_do"] <= 1
    assert "Control: the doing model planning with the showing actor's discount" in (out / "report.md").read_text()
    sim = s["simulated"]
    assert sim["n_simulated_per_model"] == 2 and set(sim["models"]) == {"doing", "showing"}
    assert set(sim["directions"]) == {"steps", "prop_safe", "revisits", "safe_touched"}
    assert "## Simulated demonstrations" in (out / "report.md").read_text()
    assert "sophisticated observer" in (out / "report.md").read_text()
    assert (out / "showing.png").read_bytes()[:4] == b"\x89PNG"


@needs_data
def test_the_judgments_ids_are_the_learner_files_and_the_naive_p_safe_is_the_shared_api(run):
    _, out = run
    with open(DATA / "learning_responses.csv", newline="") as fh:
        ids = {(r["teacher_id"], r["rf"]) for r in csv.DictReader(fh)}
    _, rows = _rows(out / "judgments.csv")
    assert {(r["teacher_id"], r["rf"]) for r in rows} <= ids
    s = _strict((out / "summary.json").read_text())
    data = load(DATA)
    r = next(r for r in rows if r["model"] == "naive" and r["color"] == "blue")
    demo = data.demonstration("S" + r["teacher_id"][2:], r["rf"])
    p = naive_posterior(data.grid, demo, s["observers"]["naive"]["beta"]).p_safe[-1]
    assert math.isclose(float(r["p_safe"]), p[2], rel_tol=1e-9, abs_tol=1e-12)


@needs_data
def test_each_held_out_beta_is_fitted_without_its_participant():
    data = load(DATA)
    scores = score_demos(data.grid, select_demos(data, 2), ShowingSettings(horizon=2), progress=False)
    rows = held_out(scores)
    from ppl_publicself.worlds.showing.fit import _table

    ll = _table(scores, "doing")
    parts = np.array([sc.demo.participant for sc in scores])
    for p in set(parts):
        want = grid_fit(ll[parts != p])
        assert {r["beta"] for r in rows if r["participant"] == p and r["model"] == "doing"} == {want}
    assert all(r["beta"] in BETAS for r in rows)


@needs_data
def test_the_discount_control_is_the_showing_actor_without_its_belief_term():
    """The control (doing at the showing actor's discount) against the showing actor's own search at
    lam = 0 on the same demonstrations: the same action values (the horizon search with the task
    value at its leaves is value iteration), so the held-out log-likelihoods agree."""
    from dataclasses import replace

    from ppl_publicself.worlds.showing.fit import discount_control
    from ppl_publicself.worlds.showing.planning import DoingActor

    data = load(DATA)
    settings = ShowingSettings(horizon=2)
    scores = score_demos(data.grid, select_demos(data, 1), settings, lams=(0.0,), progress=False)
    g = replace(data.grid, rewards=replace(data.grid.rewards, discount=settings.discount))
    Q = DoingActor(g).Q
    for sc in scores:
        s = list(sc.demo.state_indices(data.grid))
        q = sc.showing_q[0.0][:, sc.r, :]
        finite = np.isfinite(q)
        assert np.array_equal(finite, np.isfinite(Q[sc.r][s, :]))
        np.testing.assert_allclose(q[finite], Q[sc.r][s, :][finite], rtol=1e-9, atol=1e-9)
    ctl = held_out(scores, models=discount_control(data.grid, scores, settings.discount))
    lam0 = [r for r in held_out(scores) if r["model"] == "showing"]
    assert [r["participant"] for r in ctl] == [r["participant"] for r in lam0]
    np.testing.assert_allclose([r["loglik"] for r in ctl], [r["loglik"] for r in lam0], rtol=1e-9)


def test_the_auc_counts_ties_half():
    assert _auc(np.array([2.0, 3.0]), np.array([1.0])) == 1.0
    assert _auc(np.array([1.0]), np.array([1.0, 2.0])) == 0.25
    assert math.isnan(_auc(np.array([]), np.array([1.0])))


@pytest.mark.parametrize("make", ["missing", "empty", "no_grids"])
def test_a_bad_data_folder_is_refused_in_one_line_with_exit_2(tmp_path, capsys, make):
    path = tmp_path / "ho2016"
    if make != "missing":
        path.mkdir()
    if make == "no_grids" and DATA.is_dir():
        for f in ("teaching_trials.csv", "teaching_participants.csv", "learning_responses.csv"):
            (path / f).write_bytes((DATA / f).read_bytes())
    code = cli.main(["showing", "--data", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and err.startswith("publicself showing: error: --data")
    assert not (tmp_path / "out").exists()


@needs_data
def test_a_bad_column_is_refused_in_one_line(tmp_path, capsys):
    path = tmp_path / "ho2016"
    path.mkdir()
    for f in ("teaching_participants.csv", "learning_responses.csv", "grids.json"):
        (path / f).write_bytes((DATA / f).read_bytes())
    text = (DATA / "teaching_trials.csv").read_text().replace(",action,", ",move,", 1)
    (path / "teaching_trials.csv").write_text(text)
    code = cli.main(["showing", "--data", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "action" in err


@needs_data
def test_the_showing_actor_on_two_local_workers_writes_the_same_files(run, tmp_path):
    """``--workers 2`` spreads the showing actor's search (one task per belief weight and rf) over
    a local cluster: the CSVs are the same bytes as the run in one process, and the summary is the
    same but for its timings."""
    _, here = run
    out = tmp_path / "two"
    code = cli.main(["showing", "--data", str(DATA), "--out", str(out), "--participants", str(N_TEACHERS),
                     "--horizon", "3", "--simulated", "2", "--workers", "2"])
    assert code == 0
    for name in ("demonstrations.csv", "judgments.csv"):
        assert (out / name).read_bytes() == (here / name).read_bytes(), name
    a, b = (_strict((d / "summary.json").read_text()) for d in (here, out))
    a.pop("timing_s"), b.pop("timing_s")
    assert a == b


@needs_data
def test_the_original_settings_are_scored_and_simulated_beside_the_fitted_ones(run):
    """The original's fixed settings (nothing fitted) give the demonstrator table the authors' code
    gives for the doing model (its NLL at beta 12.5 is recomputed here from the value tables), and a
    second simulated comparison with its own directions."""
    _, out = run
    s = _strict((out / "summary.json").read_text())
    orig = s["demonstrators"]["at_original_settings"]
    assert orig["settings"] == {"doing": {"lam": None, "beta": 12.5}, "showing": {"lam": 50.0, "beta": 1.0}}
    data = load(DATA)
    from ppl_publicself.worlds.showing.fit import loglik
    from ppl_publicself.worlds.showing.planning import DoingActor

    Q = DoingActor(data.grid).Q
    demos = select_demos(data, N_TEACHERS)
    do = [d for d in demos if d.cond == "do"]
    want = np.mean([-loglik(Q[data.grid.rfs.index(d.rf)][list(d.state_indices(data.grid))], np.array(d.action_indices()),
                            12.5) for d in do])
    assert math.isclose(orig["nll_per_demonstration"]["doing"]["do"]["mean"], want, rel_tol=1e-12)
    for m in ("doing", "showing"):
        for c in ("do", "show"):
            assert orig["nll_per_demonstration"][m][c]["mean"] > 0
    assert 0 <= orig["auc_llr_show_vs_do"] <= 1
    sim = s["simulated"]["at_original_settings"]
    assert sim["settings"] == {"doing": {"beta": 12.5}, "showing": {"lam": 50.0, "beta": 1.0}}
    assert set(sim["directions"]) == {"steps", "prop_safe", "revisits", "safe_touched"}
    report = (out / "report.md").read_text()
    assert "At the original's fixed settings" in report and "At the original's fixed simulation settings" in report
