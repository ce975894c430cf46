"""The generative program: evidence per perspective, exactness in deterministic mode, symmetry,
no information leak, the degenerate whole-field case, belief feedback."""

import numpy as np
import pytest

from ppl_publicself import InputError, ObserverArea, WorldConfig, inference, models, replay
from ppl_publicself.models import build_evidence

from _episodes import LIK, hand_forward, observed_episodes, unseen_fruit_moves

PERSPECTIVES = ("privateself", "btom", "publicself")


@pytest.mark.parametrize("perspective", PERSPECTIVES)
def test_deterministic_full_world_matches_hand_forward(perspective):
    for ep in observed_episodes("full"):
        post = inference.infer(ep, models.make(perspective, likelihood=LIK), inference.Enumeration())
        ref = hand_forward(ep, perspective, LIK)
        np.testing.assert_allclose(post.p_intention, ref, atol=1e-6, rtol=0)


def test_deterministic_runs_change_something():
    # guard against a vacuous exactness test: the observer's posterior moves off even odds
    ep = observed_episodes("full")[0]
    post = inference.infer(ep, models.make("btom", likelihood=LIK), inference.Enumeration())
    assert np.abs(post.p_apple - 0.5).max() > 0.05


@pytest.mark.parametrize("perspective", PERSPECTIVES)
def test_swap_apples_and_pears_swaps_posterior(perspective):
    ep = observed_episodes("full")[1]
    sw = replay(ep.scenario.swapped(), ep.actions, ep.config, target=ep.target)
    np.testing.assert_array_equal(sw.poses, ep.poses)
    det = models.make(perspective, likelihood=LIK)
    a = inference.infer(ep, det, inference.Enumeration())
    b = inference.infer(sw, det, inference.Enumeration())
    np.testing.assert_allclose(a.p_apple, b.p_pear, atol=1e-12)
    prob = models.make(perspective, belief="probabilistic", likelihood=LIK)
    shared = dict(particles=500, seed=3, populations="shared")
    a = inference.infer(ep, prob, inference.SIS(exact_states=0, **shared))
    b = inference.infer(sw, prob, inference.SIS(exact_states=0, **shared))
    # an identity of the construction (phi's slots are "target or not", never the kind), so with
    # one shared population the same seed gives the same bits with the roles swapped, Monte Carlo
    # error included
    np.testing.assert_array_equal(a.p_apple, b.p_pear)
    np.testing.assert_allclose(a.mc_se, b.mc_se, rtol=0, atol=1e-12)
    # per-hypothesis populations draw their random numbers in the order of the hypotheses, so the
    # swap holds in distribution only: within the reported errors (evidence, not an identity)
    a = inference.infer(ep, prob, inference.SIS(exact_states=0, particles=500, max_particles=500, seed=3))
    b = inference.infer(sw, prob, inference.SIS(exact_states=0, particles=500, max_particles=500, seed=3))
    assert (np.abs(a.p_apple - b.p_pear) <= 3 * np.hypot(a.mc_se, b.mc_se) + 0.01).all()


def test_moving_fruits_the_observer_never_sees_does_not_leak():
    ep = observed_episodes("full")[0]
    f, moved = next(unseen_fruit_moves(ep))
    assert moved.scenario.fruits[f].cell != ep.scenario.fruits[f].cell
    for belief, engine in (("deterministic", inference.Enumeration()),
                           ("probabilistic", inference.SIS(exact_states=0, particles=300, max_particles=300, seed=1))):
        spec = models.make("btom", belief=belief, likelihood=LIK)
        np.testing.assert_array_equal(inference.infer(ep, spec, engine).p_intention,
                                      inference.infer(moved, spec, engine).p_intention)
    # PublicSelf also reads the actor's own view, which sees the moved fruit elsewhere: what the
    # observer attributes is unchanged, the constant factors of that view only round differently
    spec = models.make("publicself", likelihood=LIK)
    np.testing.assert_allclose(inference.infer(ep, spec, inference.Enumeration()).p_intention,
                               inference.infer(moved, spec, inference.Enumeration()).p_intention, rtol=0, atol=1e-12)


def test_whole_field_area_makes_the_perspectives_agree():
    cfg = WorldConfig(observer_area=ObserverArea(cols=(0, 24)))
    ep0 = observed_episodes("full")[0]
    ep = replay(ep0.scenario, ep0.actions, cfg, target=ep0.target)
    posts = [inference.infer(ep, models.make(p, likelihood=LIK), inference.Enumeration()).p_intention
             for p in PERSPECTIVES]
    np.testing.assert_allclose(posts[0], posts[1], atol=1e-9)
    np.testing.assert_allclose(posts[0], posts[2], atol=1e-9)


def test_evidence_of_btom_reads_only_what_the_observer_sees():
    ep = observed_episodes("full")[0]
    ev = build_evidence(ep, "btom")
    inside = ep.flags("observer_sees_actor")
    assert ev.witnessed.numpy().tolist() == inside[:-1].tolist()
    assert ev.revealed.numpy().tolist() == ep.flags("observer_sees_fruit")[0].tolist()
    # latent fruits have a uniform prior over free cells outside the area
    for f in np.flatnonzero(~ev.revealed.numpy()):
        row = ev.cell_prior[f].numpy()
        assert np.isclose(row.sum(), 1.0) and (row[ev.observer_visible_cell.numpy()] == 0).all()


def test_make_rejects_bad_settings():
    with pytest.raises(InputError, match="perspective = 'observer'"):
        models.make("observer")
    with pytest.raises(InputError, match="belief = 'fuzzy'"):
        models.make("btom", belief="fuzzy")
    with pytest.raises(InputError, match="p_detect = 1.5"):
        models.make("btom", p_detect=1.5)
    with pytest.raises(InputError, match="prior"):
        models.make("btom", prior=(0, 0))


def test_episode_from_other_world_settings_is_refused():
    ep = observed_episodes("full")[0]
    spec = models.make("btom", likelihood=LIK, config=WorldConfig.small())
    with pytest.raises(InputError, match="other world settings"):
        spec.condition(ep)


@pytest.mark.parametrize("perspective", PERSPECTIVES)
def test_deterministic_matches_hand_forward_with_the_shipped_pi_meta(perspective):
    from ppl_publicself.paper.episodes import shipped_episode
    from ppl_publicself.policies import MetaLikelihood

    lik = MetaLikelihood()
    for name in ("misleading_pi_p", "simple_pi_a"):
        ep = shipped_episode(name)
        post = inference.infer(ep, models.make(perspective, likelihood=lik), inference.Enumeration())
        # the model computes single-precision features (as pi_meta does); the hand forward double
        np.testing.assert_allclose(post.p_intention, hand_forward(ep, perspective, lik), atol=5e-6, rtol=0)


def test_pi_meta_refuses_episodes_of_other_world_settings():
    ep = observed_episodes("small", n=1, min_observed=1, need_attributed=False)[0]
    with pytest.raises(InputError, match=r"pi_meta.pt was trained with rows = 7 \(on a 25x7 field\)"):
        models.make("btom").condition(ep)


def test_models_never_import_inference():
    import ast
    from pathlib import Path

    import ppl_publicself.models as m

    for path in Path(m.__file__).parent.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                names = [node.module or ""] if isinstance(node, ast.ImportFrom) else [a.name for a in node.names]
                assert not any("inference" in n for n in names), (path.name, names)
