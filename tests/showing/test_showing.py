"""The showing world (Ho et al. 2016, 2018) against the data under ../shared/data/ho2016.

The data are not shipped with the package; the tests that need them read the copy beside the
repository and are skipped only where that copy is absent (CI has it)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from ppl_publicself.errors import InputError
from ppl_publicself.worlds.showing import (ACTIONS, RF_CODES, DoingActor, Grid, ObserverModel, ShowingEnv,
                                           action_table, brute_force_q, load, naive_observer, naive_posterior,
                                           observe, value_iteration)
from ppl_publicself.worlds.showing.planning import boltzmann

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "ho2016"
needs_data = pytest.mark.skipif(not (DATA / "grids.json").is_file() and os.environ.get("CI", "") in ("", "local"),
                                reason=f"Ho et al.'s data not found at {DATA}: the CSV copy of the pickles in "
                                "github.com/smilli/pedagogy-exps (or markkho/demonstration-teach-learn), with grids.json")

#: the README's picture of the task, top row first (S start, G goal; both white/yellow)
PICTURE = ["y=4  . o o o o .",
           "y=3  . o p p p .",
           "y=2  S o p c c G",
           "y=1  . o p p c .",
           "y=0  . c c c c ."]


@pytest.fixture(scope="module")
def data():
    return load(DATA)


@pytest.fixture(scope="module")
def grid(data):
    return data.grid


def tiny() -> Grid:
    """A 3 x 2 grid: start bottom left, goal bottom right, one tile of each colour."""
    return Grid.from_layout([".op", "cpy"], start=(0, 0), goal=(2, 0))


# ---------------------------------------------------------------------- the world
@needs_data
def test_the_grid_rebuilt_from_grids_json_is_the_readmes_picture(grid):
    assert (grid.width, grid.height) == (6, 5)
    for line in PICTURE:
        y = int(line[2])
        for x, ch in enumerate(line[5:].split()):
            want = {"S": ".", "G": "y"}.get(ch, ch)
            assert grid.feature(x, y) == want, (x, y)
    assert grid.start == (0, 2) and grid.goal == (5, 2)
    assert grid.rfs == RF_CODES == ("ooo", "oox", "oxo", "oxx", "xoo", "xox", "xxo", "xxx")
    assert grid.rewards.discount == 0.99


@needs_data
def test_moves_rewards_and_the_absorbing_goal(grid):
    s0 = grid.start_state
    assert grid.actions(s0) == ("^", "v", ">")  # west is off the grid: not offered
    assert grid.actions(grid.state(5, 4)) == ("v", "<")
    assert grid.actions(grid.goal_state) == ()
    assert grid.xy(grid.step(s0, "^")) == (0, 3) and grid.xy(grid.step(s0, ">")) == (1, 2)
    with pytest.raises(InputError, match="not offered"):
        grid.step(s0, "<")
    r = grid.entry_reward("xoo")  # orange dangerous
    assert r[grid.state(1, 2)] == -10 and r[grid.state(2, 2)] == 0 and r[grid.state(3, 2)] == 0
    assert r[grid.state(0, 0)] == 0 and r[grid.goal_state] == 50
    assert grid.reward("oox", grid.state(4, 1), "^") == -10  # entering the cyan (4, 2)
    assert grid.available.sum() == 2 * (5 * 5 + 6 * 4) - 3  # every edge both ways, none out of the goal


@needs_data
def test_the_environment_steps_rewards_ends_and_renders(grid):
    env = ShowingEnv(grid, rf="xxx", render_mode="rgb_array")
    s, info = env.reset(seed=0)
    assert s == grid.start_state and info["action_mask"].tolist() == [1, 1, 1, 0]
    total, done = 0.0, False
    for a in [">"] * 5:  # straight through orange, purple, cyan, cyan into the goal
        s, r, done, trunc, info = env.step(ACTIONS.index(a))
        total += r
    assert done and not trunc and total == 4 * -10 + 50
    with pytest.raises(InputError):
        env.step(0)
    img = env.render()
    assert img.shape == (40, 48, 3) and img.dtype == np.uint8
    env.reset(options={"rf": "ooo"})
    with pytest.raises(InputError, match="not offered"):
        env.step(ACTIONS.index("<"))
    s, _ = ShowingEnv(grid).reset(seed=3)
    assert env.observation_space.contains(s)


# ---------------------------------------------------------------------- the data
@needs_data
def test_load_reads_typed_records(data, grid):
    assert len(data.demonstrations) == 464 and len(data.participants) == 58 and len(data.judgments) == 5568
    conds = {d.participant: d.cond for d in data.demonstrations}
    assert sorted(conds.values()).count("do") == 29
    d = data.demonstration("S0", "xoo")
    assert d.cond == "show" and d.states[0] == (0, 2) and d.actions[:2] == ("v", ">")
    for d in data.demonstrations:  # every demonstration starts at the start and ends by entering the goal
        assert d.states[0] == grid.start
        s = d.state_indices(grid)
        assert grid.step(s[-1], d.actions[-1]) == grid.goal_state
    j = data.judgments[0]
    assert (j.teacher, j.rf, j.colour, j.safe, j.learner_inst, j.teacher_inst) == \
        ("S50", "xoo", "cyan", True, "showing", "showing")
    assert {j.colour for j in data.judgments} == {"orange", "purple", "cyan"}


def test_load_errors_name_a_missing_path(tmp_path):
    with pytest.raises(InputError, match="no such folder") as e:
        load(tmp_path / "nowhere")
    assert e.value.field == "--data"
    with pytest.raises(InputError, match="teaching_trials.csv is missing"):
        load(tmp_path)


def _copy(tmp_path) -> Path:
    out = tmp_path / "ho2016"
    out.mkdir()
    for f in ("teaching_trials.csv", "teaching_participants.csv", "learning_responses.csv", "grids.json"):
        shutil.copy(DATA / f, out / f)
    return out


def _edit(path: Path, old: str, new: str, count: int = 1):
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, count))


@needs_data
def test_load_errors_name_a_missing_file_column_or_bad_value(tmp_path):
    root = _copy(tmp_path)
    (root / "learning_responses.csv").unlink()
    with pytest.raises(InputError, match="learning_responses.csv is missing"):
        load(root)
    shutil.copy(DATA / "learning_responses.csv", root)
    _edit(root / "learning_responses.csv", "safe_dangerous", "answer")
    with pytest.raises(InputError) as e:
        load(root)
    assert (e.value.field, e.value.value) == ("learning_responses.csv.columns", "safe_dangerous")
    shutil.copy(DATA / "learning_responses.csv", root)
    _edit(root / "learning_responses.csv", ",blue,safe,", ",green,safe,")
    with pytest.raises(InputError, match="orange, purple, blue") as e:
        load(root)
    assert e.value.field.endswith(".color") and e.value.value == "green"
    shutil.copy(DATA / "learning_responses.csv", root)
    _edit(root / "teaching_trials.csv", "S0,show,demonstration,0,xoo", "S0,show,demonstration,0,xoq")
    with pytest.raises(InputError) as e:
        load(root)
    assert e.value.field.endswith(".rf") and e.value.value == "xoq"


# ---------------------------------------------------------------------- the doing actor
def test_value_iteration_equals_brute_force_recursion_on_a_tiny_grid():
    g = tiny()
    for depth in (1, 2, 5, 8):
        Q = value_iteration(g, iterations=depth)
        for r, rf in enumerate(g.rfs):
            for s in range(g.n_states):
                if s != g.goal_state:
                    assert np.allclose(Q[r, s], brute_force_q(g, rf, s, depth), atol=1e-12), (depth, rf, s)
    Q = value_iteration(g)  # converged: the Bellman equation holds
    V = np.where(np.arange(g.n_states) == g.goal_state, 0.0, Q.max(-1))
    nxt = g.next_state
    for r, rf in enumerate(g.rfs):
        R = g.entry_reward(rf)
        for s in range(g.n_states):
            for a in range(4):
                if nxt[s, a] >= 0:
                    assert np.isclose(Q[r, s, a], R[nxt[s, a]] + 0.99 * V[r, nxt[s, a]], atol=1e-9)


def test_the_boltzmann_policy_normalises_over_offered_actions():
    g = tiny()
    lp = DoingActor(g).log_policy(2.0)
    p = np.exp(lp)
    rows = [s for s in range(g.n_states) if s != g.goal_state]
    assert np.allclose(p[:, rows].sum(-1), 1.0)
    assert np.all(p[:, ~g.available] == 0)
    assert np.allclose(np.exp(boltzmann(DoingActor(g).Q, 0.0))[:, rows].sum(-1), 1.0)
    Q = DoingActor(g).Q[0, 0]
    ok = np.isfinite(Q)
    assert np.allclose(p[0, 0, ok], np.exp(2 * Q[ok]) / np.exp(2 * Q[ok]).sum())
    with pytest.raises(InputError):
        DoingActor(g).log_policy(-1.0)


# ---------------------------------------------------------------------- the naive observer
def _forward(grid, demo, beta):
    """P(rf | actions 0..t) by plain products of the doing actor's action probabilities."""
    p = np.exp(DoingActor(grid).log_policy(beta))
    states, actions = demo.state_indices(grid), demo.action_indices()
    like = np.ones(len(grid.rfs))
    rows = []
    for s, a in zip(states, actions):
        like = like * p[:, s, a]
        rows.append(like / like.sum())
    return np.array(rows), np.log(like.sum() / len(grid.rfs))


@needs_data
@pytest.mark.parametrize("beta", [0.5, 12.5])
def test_the_naive_observer_on_the_engine_equals_a_forward_algorithm(data, grid, beta):
    actor = DoingActor(grid)
    for demo in data.demonstrations[:40:5]:
        post = naive_posterior(grid, demo, beta, actor)
        want, log_z = _forward(grid, demo, beta)
        assert post.p_rf.shape == (len(demo), 8)
        assert np.allclose(post.p_rf, want, atol=1e-10)
        assert np.isclose(post.log_evidence[-1], log_z, atol=1e-8)
        safe = grid.safe_table.astype(float)
        assert np.allclose(post.p_safe, want @ safe, atol=1e-10)


@needs_data
def test_the_naive_observer_is_causal(data, grid):
    from dataclasses import replace

    actor = DoingActor(grid)
    demo = max(data.demonstrations[:60], key=len)
    full = naive_posterior(grid, demo, 3.0, actor)
    for t in range(len(demo)):
        cut = replace(demo, states=demo.states[:t + 1], actions=demo.actions[:t + 1])
        assert np.allclose(naive_posterior(grid, cut, 3.0, actor).p_rf[-1], full.p_rf[t], atol=1e-12)


def test_the_observer_model_runs_on_a_tiny_grid_and_checks_its_evidence():
    g = tiny()
    actor = DoingActor(g)
    s0 = g.start_state
    path = [(s0, ">"), (g.step(s0, ">"), ">")]  # into the purple (1, 0), then the goal
    table = action_table(actor.log_policy(1.0), [s for s, _ in path])
    m = ObserverModel(table, [ACTIONS.index(a) for _, a in path], g.safe_table, g.rfs)
    post = observe(m)
    assert np.allclose(post.p_rf.sum(1), 1.0) and post.p_safe.shape == (2, 3)
    # entering purple is evidence that purple is safe
    assert post.p_safe[0, 1] > 0.5
    with pytest.raises(InputError, match="offers"):
        ObserverModel(table, [ACTIONS.index("<"), 2], g.safe_table, g.rfs)


@needs_data
def test_naive_observer_rejects_an_action_not_offered(grid):
    from ppl_publicself.worlds.showing import Demonstration

    bad = Demonstration("S0", "do", "ooo", "demonstration", 0, ((0, 2),), ("<",))
    with pytest.raises(InputError):
        naive_observer(grid, bad, 1.0)


@needs_data
def test_the_doing_model_reproduces_the_authors_nll_at_temperature_008(data, grid):
    """The README's re-run of the authors' code: 21.112881958 (do demos), 42.995519406 (show)."""
    lp = DoingActor(grid).log_policy(1 / 0.08)
    nll = {"do": [], "show": []}
    for d in data.demonstrations:
        r = grid.rfs.index(d.rf)
        nll[d.cond].append(-lp[r, list(d.state_indices(grid)), list(d.action_indices())].sum())
    assert len(nll["do"]) == len(nll["show"]) == 232
    assert abs(np.mean(nll["do"]) - 21.112881958) < 1e-6
    assert abs(np.mean(nll["show"]) - 42.995519406) < 1e-6
