"""Table (a) of the data README: people's statistics recomputed, and simulated teachers."""

from __future__ import annotations

import math

import pytest

from ppl_publicself.errors import InputError
from ppl_publicself.worlds.showing import ACTIONS, load
from ppl_publicself.worlds.showing.fit import PolicyCache
from ppl_publicself.worlds.showing.showing import ShowingActor, ShowingSettings
from ppl_publicself.worlds.showing.simulate import STATS, demo_stats, simulate, table_a

from .test_showing import DATA, needs_data

#: the README's "all" rows of table (a), computed there by other code from the same CSVs (its
#: precision: the digits it prints)
README_A = {"do": {"steps": (7.86, 0.005), "prop_safe": (0.495, 0.0005), "dangerous_entries": (0.77, 0.005),
                   "revisits": (0.10, 0.005), "any_revisit": (0.065, 0.0005), "safe_touched": (0.85, 0.005)},
            "show": {"steps": (10.99, 0.005), "prop_safe": (0.586, 0.0005), "dangerous_entries": (0.80, 0.005),
                     "revisits": (1.38, 0.005), "any_revisit": (0.276, 0.0005), "safe_touched": (0.97, 0.005)}}


@pytest.fixture(scope="module")
def data():
    return load(DATA)


@needs_data
@pytest.mark.parametrize("cond", ["do", "show"])
def test_people_reproduce_the_readme_table(data, cond):
    g = data.grid
    rows = [{"participant": d.participant, **demo_stats(g, d.rf, d.state_indices(g), d.action_indices())}
            for d in data.demonstrations if d.phase == "demonstration" and d.cond == cond]
    t = table_a(rows)
    for k, (want, tol) in README_A[cond].items():
        assert abs(t[k][0] - want) <= tol, (k, t[k][0], want)
        assert t[k][1] <= t[k][0] <= t[k][2]


@needs_data
def test_stats_of_a_path_written_by_hand(data):
    """Under xox (purple safe): from the start east onto orange (dangerous), purple (safe), cyan
    (dangerous), then back west onto purple; then once more east (the row at purple again is a revisit)."""
    g = data.grid
    path = [(0, 2), (1, 2), (2, 2), (3, 2), (2, 2)]  # start, orange, purple, cyan, purple again
    moves = [">", ">", ">", "<"]
    states = [g.state(*xy) for xy in path[:-1]]
    st = demo_stats(g, "xox", states, [ACTIONS.index(a) for a in moves])
    assert st["steps"] == 4
    assert st["prop_safe"] == pytest.approx(1 / 4)  # purple only (the start row counted)
    assert st["dangerous_entries"] == 2  # orange and cyan entered
    assert st["revisits"] == 0 and st["any_revisit"] == 0.0  # (2, 2) is revisited by the last move's target only
    assert st["safe_touched"] == 1.0
    again = demo_stats(g, "xox", states + [g.state(2, 2)], [ACTIONS.index(a) for a in moves + [">"]])
    assert again["revisits"] == 1
    assert math.isnan(demo_stats(g, "xxx", states, [ACTIONS.index(a) for a in moves])["safe_touched"])


@needs_data
def test_simulation_is_seeded_and_a_greedy_doer_takes_the_shortest_path(data):
    g = data.grid
    a = simulate(g, "doing", beta=2.0, n_participants=2, seed=5)
    b = simulate(g, "doing", beta=2.0, n_participants=2, seed=5)
    assert a == b and len(a) == 2 * len(g.rfs) and set(a[0]) >= set(STATS) | {"participant", "rf", "reached"}
    greedy = simulate(g, "doing", beta=1e3, n_participants=1, seed=0)
    assert next(r for r in greedy if r["rf"] == "ooo")["steps"] == 5
    assert all(r["reached"] for r in greedy)


@needs_data
def test_showing_simulation_updates_the_observer_belief(data):
    g = data.grid
    cache = PolicyCache(ShowingActor(g, ShowingSettings(horizon=2, lam=8.0)))
    rows = simulate(g, "showing", beta=1.0, n_participants=1, seed=0, showing_actor=cache)
    assert len(rows) == len(g.rfs) and all(r["steps"] >= 5 for r in rows if r["reached"])
    with pytest.raises(InputError, match="showing_actor"):
        simulate(g, "showing", beta=1.0)
