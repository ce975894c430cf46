"""Causality: a posterior at step t is the same whether or not the episode goes on after t.

For every perspective x belief mode x engine, with the observer's assumed cone equal to the true
one and wider (180 degrees), the posterior rows 0..t of the full episode are compared with those
of the episode cut after t (``Episode.prefix(t + 1)``): exact enumeration to 1e-9, SIS with the
same seed bit for bit. The default run covers the equal cone on the six shipped episodes and 5
seeded random ones at one cut point each; the ``slow`` run adds the wider cone and 20 random
episodes at two cut points each.
"""

import dataclasses

import numpy as np
import pytest

from ppl_publicself import inference, models
from ppl_publicself.inference import InferenceError
from ppl_publicself.paper.episodes import SHIPPED, shipped_episode

from _episodes import LIK, seeded_episodes

PERSPECTIVES = ("privateself", "btom", "publicself")
BELIEFS = ("deterministic", "probabilistic")
ENGINES = {"exact": lambda: inference.Enumeration(draws=20, max_states=300_000),
           # per-hypothesis populations with effort that adapts (the default scheme): the choice to
           # grow at step t must read nothing after t
           "sis": lambda: inference.SIS(exact_states=0, particles=100, seed=3, draws=20, max_particles=200)}
SHARED = lambda: inference.SIS(exact_states=0, particles=200, islands=4, seed=3, draws=20, populations="shared")  # noqa: E731
FIELDS = ("p_intention", "p_known", "p_kind_side", "ess", "log_evidence", "se", "states", "p_rationality",
          "p_goal_directed", "unresolved", "particles", "islands_eff")


def _with_cone(ep, fov):
    return ep if fov is None else dataclasses.replace(ep, config=ep.config.replace(assumed_fov_deg=fov))


def _cuts(ep, n, seed):
    T = len(ep.actions)
    rng = np.random.default_rng(seed)
    return sorted(set(int(c) for c in rng.integers(0, T - 1, size=n))) if T > 1 else []


def _check(ep, perspective, belief, engine_name, cuts, likelihood, make_engine=None, **settings):
    spec = models.make(perspective, belief=belief, likelihood=likelihood, **settings)
    make_engine = make_engine or ENGINES[engine_name]
    try:
        full = inference.infer(ep, spec, make_engine())
    except InferenceError as e:
        if engine_name == "exact":  # exact enumeration too big for this episode: it says so
            assert "states" in str(e)
            return 0
        # SIS lost every hypothesis that explains some step s (hard evidence against what it
        # dropped earlier): the episode cut after s fails the same way, so the failure is causal too
        assert "SIS lost every hypothesis" in str(e), str(e)
        s = int(str(e).split("actions[")[1].split("]")[0])
        with pytest.raises(InferenceError, match=rf"actions\[{s}\].*SIS lost"):
            inference.infer(ep.prefix(s + 1), spec, make_engine())
        return 0
    for t in cuts:
        cut = inference.infer(ep.prefix(t + 1), spec, make_engine())
        assert len(cut) == t + 1
        for name in FIELDS:
            if getattr(full, name) is None:  # e.g. the particles of exact enumeration
                assert getattr(cut, name) is None, name
                continue
            a, b = getattr(full, name)[: t + 1], getattr(cut, name)
            if engine_name == "exact" and a.dtype.kind == "f":
                np.testing.assert_allclose(b, a, rtol=0, atol=1e-9, err_msg=name, equal_nan=True)
            else:
                np.testing.assert_array_equal(b, a, err_msg=name)
        if full.draws:
            np.testing.assert_array_equal(full.draws["intention"][:, : t + 1], cut.draws["intention"])
    return len(cuts)


@pytest.mark.parametrize("fov", [None, pytest.param(180.0, marks=pytest.mark.slow)], ids=["equal_cone", "wide_cone"])
@pytest.mark.parametrize("engine_name", list(ENGINES))
@pytest.mark.parametrize("perspective", PERSPECTIVES)
def test_posterior_at_t_ignores_the_future_on_shipped_episodes(perspective, engine_name, fov):
    checked = 0
    for i, name in enumerate(SHIPPED):
        ep = _with_cone(shipped_episode(name), fov)
        for belief in BELIEFS:
            checked += _check(ep, perspective, belief, engine_name, _cuts(ep, 1, i), "pi_meta")
    assert checked > 0


@pytest.mark.parametrize("perspective", PERSPECTIVES)
def test_the_shared_population_is_causal_too(perspective):
    """The earlier scheme (one shared population in 4 islands, genealogy or islands' errors), on
    the misleading episodes in probabilistic mode."""
    for i, name in enumerate(("misleading_pi_a", "misleading_pi_p")):
        ep = shipped_episode(name)
        _check(ep, perspective, "probabilistic", "sis", _cuts(ep, 1, i), "pi_meta", make_engine=SHARED)


@pytest.mark.parametrize("n, cuts, start", [(5, 1, 100), pytest.param(20, 2, 200, marks=pytest.mark.slow)],
                         ids=["5_episodes", "20_episodes"])
@pytest.mark.parametrize("fov", [None, pytest.param(180.0, marks=pytest.mark.slow)], ids=["equal_cone", "wide_cone"])
@pytest.mark.parametrize("perspective", PERSPECTIVES)
def test_posterior_at_t_ignores_the_future_on_random_episodes(perspective, fov, n, cuts, start):
    for i, ep in enumerate(seeded_episodes("full", n, start=start)):
        ep = _with_cone(ep, fov)
        for belief in BELIEFS:
            for engine_name in ENGINES:
                _check(ep, perspective, belief, engine_name, _cuts(ep, cuts, start + i), LIK)


@pytest.mark.parametrize("perspective", ("btom", "publicself"))
def test_the_default_engine_is_causal(perspective):
    """The defaults' own path (one exact population up to 20,000 states, then replicates from 2,000
    particles, the effort grown; here capped at 4,000 to bound the time): on ``misleading_pi_p`` and
    3 seeded random full-world episodes, probabilistic beliefs, a cut episode gets the same bits."""
    default = lambda: inference.SIS(seed=3, draws=20, max_particles=4000)  # noqa: E731
    eng = default().checked()
    assert (eng.particles, eng.exact_states) == (2000, 20000)
    eps = [shipped_episode("misleading_pi_p"), *seeded_episodes("full", 3, start=100)]
    for i, ep in enumerate(eps):
        assert _check(ep, perspective, "probabilistic", "sis", _cuts(ep, 1, 50 + i), "pi_meta",
                      make_engine=default) == 1


def test_evidence_rows_are_causal():
    """Identity check of the construction: every per-step row of the evidence of a prefix equals
    the full episode's row (so the program cannot read the future)."""
    ep = shipped_episode("misleading_pi_p")
    for perspective in PERSPECTIVES:
        full = models.build_evidence(ep, perspective)
        for t in (0, 5, len(ep.actions) // 2):
            cut = models.build_evidence(ep.prefix(t + 1), perspective)
            for name in ("poses", "velocities", "actions", "witnessed", "action_observed", "reentry_side",
                         "view_factor", "exit_actions", "entry_actions", "entry_poses", "entry_velocities",
                         "away_looks"):
                np.testing.assert_array_equal(getattr(cut, name).numpy(), getattr(full, name)[: t + 1].numpy(),
                                              err_msg=f"{perspective}.{name}")
            np.testing.assert_array_equal(cut.cell_prior.numpy(), full.cell_prior.numpy())


def test_publicself_no_longer_reads_the_end_of_episode_memory():
    """The regression of the issue: a fruit the actor sees only later must not move its
    posterior earlier (probabilistic PublicSelf, exact where it runs, else the same SIS seed)."""
    for name in SHIPPED:
        ep = shipped_episode(name)
        seen_late = ep.flags("memory")[-1] & ~ep.flags("memory")[0]
        if seen_late.any():
            break
    spec = models.make("publicself", belief="probabilistic")
    full = inference.infer(ep, spec, inference.SIS(exact_states=0, particles=300, max_particles=300, seed=0, draws=0))
    first_seen = int(np.flatnonzero(ep.flags("memory")[:, np.flatnonzero(seen_late)[0]])[0])
    t = max(first_seen - 2, 0)
    cut = inference.infer(ep.prefix(t + 1), spec, inference.SIS(exact_states=0, particles=300, max_particles=300, seed=0, draws=0))
    np.testing.assert_array_equal(cut.p_intention, full.p_intention[: t + 1])


NEW = dict(rationality_grid=(0.5, 1.0, 2.0, 4.0), epsilon=0.1, edge_actions=True, away_rule="looked",
           situation_prior="nearest_kind")


@pytest.mark.parametrize("engine_name", list(ENGINES))
@pytest.mark.parametrize("perspective", ("btom", "publicself"))
def test_the_new_latents_and_edge_rules_ignore_the_future(perspective, engine_name):
    """The rationality grid, epsilon, the situation prior, the entry and exit actions and the
    "looked" away rule keep every posterior a filter: the constructed excursions (cut while the
    actor is away and just after it is back) and seeded small-world episodes."""
    from ppl_publicself.paper.constructed import back_out_and_return, long_excursion_facing

    checked = 0
    for ep in (back_out_and_return(), long_excursion_facing()):
        ins = ep.flags("observer_sees_actor")
        back = int(np.flatnonzero(~ins[:-1] & ins[1:])[0]) + 1
        cuts = [c for c in (back - 2, back, back + 1) if 0 <= c < len(ep.actions) - 1]
        for belief in BELIEFS:
            checked += _check(ep, perspective, belief, engine_name, cuts, LIK, **NEW)
    for i, ep in enumerate(seeded_episodes("small", 4, start=300)):
        for belief in BELIEFS:
            checked += _check(ep, perspective, belief, engine_name, _cuts(ep, 2, 300 + i), LIK, **NEW)
    assert checked > 0
