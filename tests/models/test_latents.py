"""The intentionality latents (an enumerated rationality, a non-goal-directed component), the
situation prior and the observer's edges (entry and exit actions), against a forward algorithm
written here from the episode's recorded flags and the world's kinematics, not from the model's
code; the settings' checks; the defaults reproduce the model without them."""

import math

import numpy as np
import pytest
import torch

from ppl_publicself import InputError, inference, models, replay
from ppl_publicself.policies import HeuristicLikelihood
from ppl_publicself.policies.features import phi

from _episodes import observed_episodes, seeded_episodes, unseen_fruit_moves

H = HeuristicLikelihood(2.0)
GRID = (0.5, 1.0, 2.0, 4.0)


def lik64(features, rationality=1.0):
    """The heuristic likelihood in double precision (the answers then agree to 1e-9)."""
    return H(features.double(), rationality)


def _in_area(cfg, xy):
    x0, x1, y0, y1 = cfg.area_bounds()
    e = 1e-9
    return (x0 - e <= xy[..., 0]) & (xy[..., 0] <= x1 + e) & (y0 - e <= xy[..., 1]) & (xy[..., 1] <= y1 + e)


def _pushes(cfg, heading):
    """What each action adds to the kept velocity (the world's step, written out again here)."""
    d = np.array([math.cos(heading), math.sin(heading)])
    k = cfg.inertia
    return [(1 - k) * cfg.speed * d, -(1 - k) * cfg.backward_speed * d, np.zeros(2), np.zeros(2), np.zeros(2)]


def hand(ep, likelihood, *, prior=(0.5, 0.5), grid=(1.0,), grid_prior=None, eps=0.0, edges=False):
    """The observer's forward algorithm over (rationality, intention) with deterministic beliefs:
    known fruits from the recorded ``attributed_sees`` flags; each seen action from the policy
    mixed with the uniform one; with ``edges``, the exit action (those that take the actor out
    of the area from the pose seen) and the entry action (each from the pose before it that
    leads to the pose seen, if that pose lies outside) marginalised. Returns P(intention),
    P(rationality) and P(goal-directed) per step."""
    cfg = ep.config
    T = len(ep.actions)
    poses, vel = ep.poses, ep.velocities
    xy = torch.tensor(ep.scenario.fruit_xy(), dtype=torch.float32)
    kinds = torch.tensor([f.kind_index for f in ep.scenario.fruits])
    known = np.logical_or.accumulate(ep.flags("attributed_sees"), axis=0)
    inside = ep.flags("observer_sees_actor")
    G = len(grid)
    gp = np.full(G, 1.0 / G) if grid_prior is None else np.asarray(grid_prior, float) / np.sum(grid_prior)
    logw = np.log(gp)[:, None] + np.log(np.asarray(prior, float) / np.sum(prior))[None, :]  # (G, 2)

    def pol(t, pose, v):
        out = np.zeros((G, 2, 5))
        for i in range(2):
            f = phi(torch.tensor(pose, dtype=torch.float32), torch.tensor(v, dtype=torch.float32),
                    (xy, kinds, torch.tensor(known[t])), i, field=(cfg.cols, cfg.rows), speed=cfg.speed,
                    view_range=cfg.view_range)
            for g, r in enumerate(grid):
                out[g, i] = np.exp(likelihood(f[None], r)[0].double().numpy())
        return out

    def mix(p_goal, n):  # (1 - eps) P(evidence | goal-directed) + eps n / 5
        return (1 - eps) * p_goal + eps * n / 5

    p_int, p_rat, p_goal = [], [], []
    for t in range(T):
        post = np.exp(logw - np.logaddexp.reduce(logw.ravel()))
        if edges and t > 0 and inside[t] and not inside[t - 1]:
            # entry: a_{t-1} seen from its end, pose t
            vt = vel[t]
            ok, terms = 0, np.zeros((G, 2))
            turn = math.radians(cfg.turn_deg)
            for a in range(5):
                head = poses[t, 2] + {2: turn, 3: -turn}.get(a, 0.0)
                head = (head + math.pi) % (2 * math.pi) - math.pi
                pre_v = (vt - _pushes(cfg, poses[t, 2])[a]) / cfg.inertia
                pre = np.array([poses[t, 0] - vt[0], poses[t, 1] - vt[1], head])
                if not _in_area(cfg, pre[:2]):
                    ok += 1
                    terms += pol(t, pre, pre_v)[..., a]
            logw = logw + np.log(mix(terms, ok))
            post = np.exp(logw - np.logaddexp.reduce(logw.ravel()))
        goal = 1 - eps
        if inside[t] and inside[t + 1]:
            p = pol(t, poses[t], vel[t])[..., ep.actions[t]]
            m = mix(p, 1)
            goal = float((post * (1 - eps) * p).sum() / (post * m).sum())
            logw = logw + np.log(m)
        elif edges and inside[t] and not inside[t + 1]:
            v_new = [cfg.inertia * vel[t] + u for u in _pushes(cfg, poses[t, 2])]
            gone = np.array([not _in_area(cfg, poses[t, :2] + v) for v in v_new])
            gone = gone if gone.any() else np.ones(5, bool)
            p = pol(t, poses[t], vel[t])[..., gone].sum(-1)
            m = mix(p, int(gone.sum()))
            goal = float((post * (1 - eps) * p).sum() / (post * m).sum())
            logw = logw + np.log(m)
        post = np.exp(logw - np.logaddexp.reduce(logw.ravel()))
        p_int.append(post.sum(0))
        p_rat.append(post.sum(1))
        p_goal.append(goal)
    return np.array(p_int), np.array(p_rat), np.array(p_goal)


def _edge_episodes():
    """Seeded small-world episodes in which the observer sees the actor leave and come back."""
    out = []
    for ep in seeded_episodes("small", 12):
        ins = ep.flags("observer_sees_actor")
        if (ins[:-1] & ~ins[1:]).any() and (~ins[:-1] & ins[1:]).any():
            out.append(ep)
    assert len(out) >= 2, "no seeded small-world episode in which the actor leaves and comes back"
    return out[:3]


CASES = {"grid": dict(rationality_grid=GRID), "epsilon": dict(epsilon=0.2),
         "grid_prior_epsilon": dict(rationality_grid=GRID, rationality_prior=(1, 2, 3, 4), epsilon=0.1),
         "edges": dict(edge_actions=True), "all": dict(rationality_grid=GRID, epsilon=0.1, edge_actions=True)}


def _hand_kw(kw):
    return dict(grid=kw.get("rationality_grid", (1.0,)), grid_prior=kw.get("rationality_prior"),
                eps=kw.get("epsilon", 0.0), edges=kw.get("edge_actions", False))


@pytest.mark.parametrize("case", list(CASES))
def test_deterministic_btom_matches_the_hand_written_forward_algorithm(case):
    kw = CASES[case]
    eps_ = _edge_episodes() + list(observed_episodes("full")[:1])
    moved = 0.0
    for ep in eps_:
        post = inference.infer(ep, models.make("btom", likelihood=lik64, **kw), inference.Enumeration(draws=0))
        p_int, p_rat, p_goal = hand(ep, lik64, **_hand_kw(kw))
        np.testing.assert_allclose(post.p_intention, p_int, atol=1e-9, rtol=0)
        np.testing.assert_allclose(post.p_rationality, p_rat, atol=1e-9, rtol=0)
        np.testing.assert_allclose(post.p_goal_directed, p_goal, atol=1e-9, rtol=0)
        base = inference.infer(ep, models.make("btom", likelihood=lik64), inference.Enumeration(draws=0))
        moved = max(moved, float(np.abs(post.p_apple - base.p_apple).max()))
    assert moved > 1e-3  # not vacuous: the new latent or rule changes the answer somewhere


def test_degenerate_settings_reproduce_the_model_without_them():
    """A one-point grid at 1, epsilon 0, a situation prior of weight 0 and the edges on an
    episode the actor never leaves: the answers of the defaults, to 1e-9 (exact) and bit for bit
    (SIS with one seed, where the engine path is the same)."""
    ep = observed_episodes("full")[0]
    for persp in ("privateself", "btom", "publicself"):
        base = inference.infer(ep, models.make(persp, likelihood=lik64), inference.Enumeration(draws=0))
        for kw in (dict(rationality_grid=(1.0,)), dict(epsilon=0.0), dict(situation_prior="nearest_kind",
                                                                          situation_weight=0.0)):
            post = inference.infer(ep, models.make(persp, likelihood=lik64, **kw), inference.Enumeration(draws=0))
            np.testing.assert_allclose(post.p_intention, base.p_intention, atol=1e-9, rtol=0)
            np.testing.assert_allclose(post.log_evidence, base.log_evidence, atol=1e-9, rtol=0)
    # privateself sees the actor always: no edges
    base = inference.infer(ep, models.make("privateself", likelihood=lik64), inference.Enumeration(draws=0))
    post = inference.infer(ep, models.make("privateself", likelihood=lik64, edge_actions=True),
                           inference.Enumeration(draws=0))
    np.testing.assert_array_equal(post.p_intention, base.p_intention)
    spec = models.make("btom", belief="probabilistic", likelihood=lik64)
    for kw in (dict(epsilon=0.0), dict(situation_prior="facing_kind", situation_weight=0.0)):
        a = inference.infer(ep, spec, inference.SIS(exact_states=0, particles=200, max_particles=200, seed=2, draws=5))
        b = inference.infer(ep, spec.replace(**kw), inference.SIS(exact_states=0, particles=200, max_particles=200, seed=2, draws=5))
        np.testing.assert_array_equal(a.p_intention, b.p_intention)


@pytest.mark.parametrize("perspective", ["btom", "publicself"])
def test_latents_keep_the_apple_pear_swap(perspective):
    ep = observed_episodes("full")[1]
    sw = replay(ep.scenario.swapped(), ep.actions, ep.config, target=ep.target)
    kw = dict(rationality_grid=GRID, epsilon=0.1, edge_actions=True, situation_prior="nearest_kind")
    det = models.make(perspective, likelihood=H, **kw)
    a = inference.infer(ep, det, inference.Enumeration(draws=0))
    b = inference.infer(sw, det, inference.Enumeration(draws=0))
    np.testing.assert_allclose(a.p_apple, b.p_pear, atol=1e-12)
    np.testing.assert_allclose(a.p_rationality, b.p_rationality, atol=1e-12)
    np.testing.assert_allclose(a.p_goal_directed, b.p_goal_directed, atol=1e-12)
    prob = models.make(perspective, belief="probabilistic", likelihood=H, away_rule="looked", **kw)
    # an identity of the shared population's construction (per-hypothesis populations keep the
    # swap in distribution only, see test_models)
    a = inference.infer(ep, prob, inference.SIS(exact_states=0, particles=300, seed=3, draws=0, populations="shared"))
    b = inference.infer(sw, prob, inference.SIS(exact_states=0, particles=300, seed=3, draws=0, populations="shared"))
    np.testing.assert_allclose(a.p_apple, b.p_pear, atol=1e-12)
    np.testing.assert_allclose(a.p_rationality, b.p_rationality, atol=1e-12)


def test_situation_prior_from_what_the_subject_sees_at_spawn():
    """The prior leans to the kind of the nearest fruit the observer sees at step 0 (computed
    here from the scenario), by the weight given; nothing when the observer does not see the
    actor at step 0; the posterior is the hand forward algorithm's with that prior."""
    cfg = None
    checked = 0
    for ep in seeded_episodes("full", 8):
        cfg = ep.config
        seen0 = bool(ep.flags("observer_sees_actor")[0])
        vis = ep.flags("observer_sees_fruit")[0]
        spec = models.make("btom", likelihood=lik64, situation_prior="nearest_kind", situation_weight=0.6)
        model = spec.condition(ep)
        if not seen0 or not vis.any():
            assert model.situation_kind is None
            continue
        xy = ep.scenario.fruit_xy()
        d = np.hypot(*(xy - ep.poses[0, :2]).T)
        kinds = np.array([f.kind_index for f in ep.scenario.fruits])
        near = {k: d[vis & (kinds == k)].min() for k in (0, 1) if (vis & (kinds == k)).any()}
        want = min(near, key=near.get)
        assert model.situation_kind == want
        prior = np.array([0.2, 0.2])
        prior[want] += 0.6
        np.testing.assert_allclose(model.intention_probs.numpy(), prior, atol=1e-15)
        post = inference.infer(ep, spec, inference.Enumeration(draws=0))
        np.testing.assert_allclose(post.p_intention, hand(ep, lik64, prior=tuple(prior))[0], atol=1e-9, rtol=0)
        checked += 1
    assert checked >= 2, cfg


def test_situation_prior_reads_only_what_the_subject_sees_at_step_0():
    """No leak: moving a fruit the observer never sees leaves the BToM situation prior as it
    is; PublicSelf counts only the fruits the actor itself sees in the area at step 0."""
    for ep in seeded_episodes("full", 8):
        if not ep.flags("observer_sees_actor")[0]:
            continue
        moved = next(unseen_fruit_moves(ep), None)
        if moved is None:
            continue
        f, new = moved
        for persp in ("btom", "publicself"):
            spec = models.make(persp, likelihood=H, situation_prior="nearest_kind")
            assert spec.condition(ep).situation_kind == spec.condition(new).situation_kind
        sees0 = ep.flags("actor_sees")[0] & ep.flags("observer_sees_fruit")[0]
        k = models.make("publicself", likelihood=H, situation_prior="nearest_kind").condition(ep).situation_kind
        assert (k is None) == (not sees0.any())
        return
    pytest.fail("no seeded episode with the actor seen at spawn and a fruit the observer never sees")


def test_the_new_settings_are_checked():
    bad = [(dict(rationality_grid=()), "rationality_grid"), (dict(rationality_grid=(1, -2)), "rationality_grid"),
           (dict(rationality_grid=(1, 2), rationality_prior=(1,)), "rationality_prior"),
           (dict(rationality_prior=(1, 1)), "rationality_prior"), (dict(rationality_grid=(1, 2), rationality=2.0),
                                                                   "rationality = 2"),
           (dict(epsilon=1.0), "epsilon = 1"), (dict(epsilon=-0.1), "epsilon"),
           (dict(situation_prior="spawn"), "situation_prior = 'spawn'"), (dict(situation_weight=2), "situation_weight"),
           (dict(edge_actions="yes"), "edge_actions"), (dict(away_rule="far"), "away_rule = 'far'")]
    for kw, match in bad:
        with pytest.raises(InputError, match=match):
            models.make("btom", likelihood=H, **kw)
    spec = models.make("btom", likelihood=H, rationality_grid=GRID)
    assert spec.settings.rationality_prior == (0.25,) * 4
    with pytest.raises(InputError, match="rationality"):
        models.program(spec, observed_episodes("full")[0], rationality="param")


def test_results_export_the_new_posteriors(tmp_path):
    ep = _edge_episodes()[0]
    post = inference.infer(ep, models.make("btom", likelihood=H, rationality_grid=GRID, epsilon=0.1),
                           inference.Enumeration(draws=20))
    df = post.to_dataframe()
    assert [c for c in df.columns if c.startswith("p_rationality_")] == ["p_rationality_0.5", "p_rationality_1",
                                                                         "p_rationality_2", "p_rationality_4"]
    np.testing.assert_allclose(df[[f"p_rationality_{g:g}" for g in GRID]].sum(axis=1), 1.0, atol=1e-12)
    assert ((df["p_goal_directed"] >= 0) & (df["p_goal_directed"] <= 1)).all()
    idata = post.to_inference_data()
    assert idata.probabilities["p_rationality"].shape[-1] == 4 and "p_goal_directed" in idata.probabilities
    assert idata.probabilities.attrs["rationality_grid"] == list(GRID) and idata.probabilities.attrs["epsilon"] == 0.1
    idata.to_netcdf(tmp_path / "post.nc")  # netCDF takes the attributes
    base = inference.infer(ep, models.make("btom", likelihood=H), inference.Enumeration(draws=0)).to_dataframe()
    assert not any(c.startswith("p_rationality") or c == "p_goal_directed" for c in base.columns)


def test_new_settings_do_not_leak_fruits_the_observer_never_sees():
    """With every new setting on, moving a fruit the observer never sees (to another cell it never
    sees, same poses) leaves BToM's posteriors as they are, exact and SIS with one seed."""
    from ppl_publicself.paper.constructed import long_excursion_facing

    found = None
    for ep in (*seeded_episodes("full", 10), long_excursion_facing()):
        ins = ep.flags("observer_sees_actor")
        if (ins[:-1] & ~ins[1:]).any() and (~ins[:-1] & ins[1:]).any():  # an exit and an entry
            found = next(unseen_fruit_moves(ep), None)
            if found is not None:
                break
    assert found is not None
    f, moved = found
    kw = dict(rationality_grid=GRID, epsilon=0.1, edge_actions=True, situation_prior="nearest_kind")
    for belief, engine, extra in (("deterministic", inference.Enumeration(draws=0), {}),
                                  ("probabilistic", inference.SIS(exact_states=0, particles=300, max_particles=300, seed=1, draws=0),
                                   {"away_rule": "looked"})):
        s = models.make("btom", belief=belief, likelihood=H, **kw, **extra)
        a, b = inference.infer(ep, s, engine), inference.infer(moved, s, engine)
        for name in ("p_intention", "p_rationality", "p_goal_directed", "p_known"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
