"""The showing actor (planning in the naive observer's belief MDP) and the sophisticated observer."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from ppl_publicself.errors import InputError
from ppl_publicself.worlds.showing import (ACTIONS, Demonstration, Grid, ShowingActor, ShowingSettings, discretised_q,
                                           naive_beliefs, observe, sophisticated_observer, value_iteration)

from ppl_publicself.inference.interface import SequentialModel

from .test_showing import DATA, needs_data


def three_by_three() -> Grid:
    """The reduced problem: a 3 x 3 grid, two rfs that differ in orange only."""
    return Grid.from_layout([".o.", ".py", ".c."], start=(0, 1), goal=(2, 1), rfs=("ooo", "xoo"))


def _plain_q(actor: ShowingActor, r: int, s: int, logb: np.ndarray, depth: int) -> np.ndarray:
    """The horizon-``depth`` values by plain recursion (no memo), from the module's definition."""
    g, st = actor.grid, actor.settings
    q = np.full(4, -np.inf)
    for a in g.actions(s):
        ai = ACTIONS.index(a)
        s2 = g.step(s, a)
        lb2 = logb + actor.obs_logpol[:, s, ai]
        lb2 = lb2 - np.logaddexp.reduce(lb2)
        gain = math.exp(lb2[r]) - math.exp(logb[r]) if st.change == "linear" else lb2[r] - logb[r]
        if s2 == g.goal_state:
            cont = 0.0
        elif depth == 1:
            cont = actor.V[r, s2]
        else:
            cont = _plain_q(actor, r, s2, lb2, depth - 1).max()
        q[ai] = actor.R[r, s2] + st.lam * gain + st.discount * cont
    return q


def test_the_memoised_search_equals_plain_recursion():
    g = three_by_three()
    actor = ShowingActor(g, ShowingSettings(horizon=5, observer_beta=0.7))
    for r, rf in enumerate(g.rfs):
        for s in range(g.n_states):
            if s != g.goal_state:
                assert np.allclose(actor.q(rf, s), _plain_q(actor, r, s, actor.prior, 5), atol=1e-9)


def test_without_belief_reward_the_showing_actor_is_the_doing_actor():
    g = three_by_three()
    actor = ShowingActor(g, ShowingSettings(lam=0.0, horizon=2))
    Q = value_iteration(replace(g, rewards=replace(g.rewards, discount=0.9)))
    for r, rf in enumerate(g.rfs):
        assert np.allclose(actor.q(rf, g.start_state), Q[r, g.start_state], atol=1e-9)
    assert actor.error_bound() == 0.0


@pytest.mark.parametrize("lam,observer_beta", [(50.0, 1 / 3), (20.0, 1.0)])
def test_the_horizon_search_against_the_exact_belief_mdp_on_a_3x3_grid(lam, observer_beta):
    """The discretised solve converges in its bins (4001 vs 16001: below 1e-3) and stands for the
    exact one; the horizon-6 search is within 1e-3 of it (the bound lam 0.9**6 is ~27 lam / 50)."""
    g = three_by_three()
    for rf in g.rfs:
        st = ShowingSettings(lam=lam, observer_beta=observer_beta, horizon=6)
        actor = ShowingActor(g, st)
        fine, ls = discretised_q(actor, rf, bins=16001)
        coarse, ls_c = discretised_q(actor, rf, bins=4001)
        i, j = np.argmin(np.abs(ls)), np.argmin(np.abs(ls_c))
        ref = fine[g.start_state, i]
        assert np.allclose(coarse[g.start_state, j], ref, atol=1e-3)
        q = actor.q(rf, g.start_state)
        ok = np.isfinite(ref)
        err = np.abs(q[ok] - ref[ok]).max()
        assert err < 1e-3 <= actor.error_bound()
        p, p_ref = np.exp(actor.log_policy(rf, g.start_state)), np.exp(ref[ok] - np.logaddexp.reduce(ref[ok]))
        assert np.abs(p[ok] - p_ref).max() < 1e-3
        # a shallow horizon is visibly wrong, and within its bound
        shallow = ShowingActor(g, replace(st, horizon=2))
        err2 = np.abs(shallow.q(rf, g.start_state)[ok] - ref[ok]).max()
        assert 1e-2 < err2 <= shallow.error_bound()


def test_the_showing_actor_detours_to_show_a_safe_colour():
    """Under ooo the doing actor walks straight east through the purple (P > 0.999); the showing
    actor often goes north first, through the orange, to show that orange is safe too."""
    g = three_by_three()
    show = ShowingActor(g, ShowingSettings(lam=50.0, horizon=6))
    plain = ShowingActor(g, ShowingSettings(lam=0.0, horizon=6))
    p_show, p_do = np.exp(show.log_policy("ooo", g.start_state)), np.exp(plain.log_policy("ooo", g.start_state))
    assert p_do[ACTIONS.index(">")] > 0.999
    assert p_show[ACTIONS.index("^")] > 0.2 and p_show[ACTIONS.index(">")] < 0.8


def test_the_log_change_utility_plans_too_without_a_bound():
    g = three_by_three()
    actor = ShowingActor(g, ShowingSettings(lam=5.0, horizon=6, change="log"))
    ref, ls = discretised_q(actor, "ooo", bins=16001)
    q = actor.q("ooo", g.start_state)
    ok = np.isfinite(q)
    assert np.abs(q[ok] - ref[g.start_state, np.argmin(np.abs(ls))][ok]).max() < 1e-3
    assert actor.error_bound() == math.inf


def test_settings_are_checked():
    for kw in ({"lam": -1.0}, {"discount": 1.0}, {"horizon": 0}, {"change": "ratio"}, {"beta": float("nan")}):
        with pytest.raises(InputError):
            ShowingSettings(**kw)
    with pytest.raises(InputError, match="two rfs"):
        discretised_q(ShowingActor(Grid.from_layout([".o.", ".py", ".c."], (0, 1), (2, 1))), "ooo")


def _forward(table: np.ndarray, actions) -> np.ndarray:
    like = np.ones(table.shape[1])
    rows = []
    for t, a in enumerate(actions):
        like = like * np.exp(table[t, :, a])
        rows.append(like / like.sum())
    return np.array(rows)


def test_the_sophisticated_observer_inverts_the_showing_actor_on_the_engine():
    g = three_by_three()
    actor = ShowingActor(g, ShowingSettings(horizon=5))
    demo = Demonstration("T", "show", "ooo", "demonstration", 0, ((0, 1), (0, 2), (1, 2), (2, 2)), ("^", ">", ">", "v"))
    states, actions = demo.state_indices(g), demo.action_indices()
    m = sophisticated_observer(actor, demo)
    assert isinstance(m, SequentialModel)
    post = observe(m)
    beliefs = naive_beliefs(actor, states, actions)
    table = np.stack([np.stack([actor.log_policy(rf, s, b) for rf in g.rfs]) for s, b in zip(states, beliefs)])
    assert np.allclose(post.p_rf, _forward(table, actions), atol=1e-10)
    assert post.p_true("ooo")[-1] > 0.5  # the detour through orange says orange is safe
    # causal: the row at t is the last row of the demonstration cut after t
    for t in range(len(demo)):
        cut = replace(demo, states=demo.states[:t + 1], actions=demo.actions[:t + 1])
        assert np.allclose(observe(sophisticated_observer(actor, cut)).p_rf[-1], post.p_rf[t], atol=1e-12)


@needs_data
def test_the_sophisticated_observer_runs_on_a_human_demonstration():
    from ppl_publicself.worlds.showing import load

    data = load(DATA)
    actor = ShowingActor(data.grid, ShowingSettings(horizon=4))
    post = observe(sophisticated_observer(actor, data.demonstration("S0", "xoo")))
    assert post.p_safe.shape == (7, 3) and np.all((post.p_safe >= 0) & (post.p_safe <= 1 + 1e-12))


@needs_data
def test_the_search_equals_plain_recursion_on_the_task_grid_at_a_demonstrations_beliefs():
    """The search on the task's grid, at the naive observer's beliefs along a human demonstration
    (not the prior), for every rf, with both belief-change utilities."""
    from ppl_publicself.worlds.showing import load
    from ppl_publicself.worlds.showing.study import select_demos

    data = load(DATA)
    g, demo = data.grid, select_demos(data, 1)[3]
    for change in ("linear", "log"):
        actor = ShowingActor(g, ShowingSettings(horizon=3, lam=8.0, change=change))
        states, actions = demo.state_indices(g), demo.action_indices()
        for s, b in list(zip(states, naive_beliefs(actor, states, actions)))[::3]:
            for r, rf in enumerate(g.rfs):
                got, want = actor.q(rf, s, b), _plain_q(actor, r, s, b, 3)
                assert np.array_equal(np.isfinite(got), np.isfinite(want)) and np.isfinite(got).any()
                assert np.allclose(got[np.isfinite(got)], want[np.isfinite(want)], atol=1e-9, rtol=0), (change, s, rf)
