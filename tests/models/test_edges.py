"""The observer's edges in the probabilistic mode: the whole-episode program and the exact engine
agree with every new setting on; the "looked" found-while-away chances by hand; the excursion
cases of the issue (backing out facing away changes little, a long excursion facing the far side
much)."""

import math

import numpy as np
import pytest
import torch
from pyro import poutine
from pyro.infer import TraceEnum_ELBO

from ppl_publicself import inference, models
from ppl_publicself.paper.constructed import back_out_and_return, long_excursion_facing
from ppl_publicself.policies import HeuristicLikelihood
from ppl_publicself.world import geometry

from _episodes import seeded_episodes

H = HeuristicLikelihood(2.0)
ALL = dict(rationality_grid=(0.5, 2.0), epsilon=0.1, edge_actions=True, away_rule="looked",
           situation_prior="nearest_kind")


def lik64(features, rationality=1.0):
    return H(features.double(), rationality)


def log_evidence(prog) -> float:
    return -TraceEnum_ELBO(max_plate_nesting=0).loss(prog, lambda: None)


@pytest.mark.parametrize("belief", ["deterministic", "probabilistic"])
@pytest.mark.parametrize("perspective", ["btom", "publicself"])
def test_program_and_engine_agree_with_every_new_setting(perspective, belief):
    """Two drivers of the one story (TraceEnum_ELBO on the whole-episode program, the exact
    engine's forward algorithm): log evidence to 1e-9, and P(intention), P(rationality) from
    conditioning the program's sites."""
    checked = 0
    for ep in seeded_episodes("small", 6):
        ins = ep.flags("observer_sees_actor")
        if not (~ins[:-1] & ins[1:]).any():
            continue  # no re-entry: the edges and the away rule would not be exercised
        spec = models.make(perspective, belief=belief, likelihood=lik64, **ALL)
        exact = inference.infer(ep, spec, inference.Enumeration(draws=0))
        prog = models.program(spec, ep)
        le = log_evidence(prog)
        assert le == pytest.approx(exact.log_evidence[-1], abs=1e-9)
        le0 = log_evidence(poutine.condition(prog, {"iota": torch.tensor(0)}))
        assert math.exp(le0 - le) == pytest.approx(exact.p_apple[-1], abs=1e-9)
        lr = log_evidence(poutine.condition(prog, {"rationality_index": torch.tensor(1)}))
        assert math.exp(lr - le) == pytest.approx(exact.p_rationality[-1, 1], abs=1e-9)
        # and the settings matter here (not a vacuous agreement)
        base = inference.infer(ep, models.make(perspective, belief=belief, likelihood=lik64),
                               inference.Enumeration(draws=0))
        assert abs(base.log_evidence[-1] - exact.log_evidence[-1]) > 1e-3
        checked += 1
    assert checked >= 2


def _imagined(cfg, left, back, gap):
    """The out-and-back poses, written again from the rule's statement."""
    n = gap - 1
    n1 = (n + 1) // 2
    out = []

    def stride(p, v):
        d = np.array([math.cos(p[2]), math.sin(p[2])])
        return d * cfg.speed if v @ d >= 0 else -d * cfg.backward_speed

    s = stride(*left)
    out += [(left[0][0] + (k + 1) * s[0], left[0][1] + (k + 1) * s[1], left[0][2]) for k in range(n1)]
    s = stride(*back)
    out += [(back[0][0] - k * s[0], back[0][1] - k * s[1], back[0][2]) for k in range(n - n1, 0, -1)]
    out = np.array(out)
    out[:, 0] = out[:, 0].clip(cfg.actor_radius, cfg.cols - cfg.actor_radius)
    out[:, 1] = out[:, 1].clip(cfg.actor_radius, cfg.rows - cfg.actor_radius)
    return out


@pytest.mark.parametrize("make_ep", [back_out_and_return, long_excursion_facing])
def test_looked_rule_notice_chances_by_hand(make_ep):
    """At the step the actor comes back, the chance to notice each unknown fruit is
    ``sum_c w(c) q(c)`` with ``q(c) = 1 - (1 - p_detect [c in cone]) (1 - p_detect) ** n_c``,
    ``n_c`` the imagined unseen poses whose assumed cone covers outside cell ``c``."""
    ep = make_ep()
    cfg = ep.config
    ins = ep.flags("observer_sees_actor")
    t_out = int(np.flatnonzero(ins[:-1] & ~ins[1:])[0])
    t_back = int(np.flatnonzero(~ins[:-1] & ins[1:])[0]) + 1
    model = models.make("btom", belief="probabilistic", likelihood=H, away_rule="looked").condition(ep)
    ev = model.evidence
    poses = _imagined(cfg, (ep.poses[t_out], ep.velocities[t_out]), (ep.poses[t_back], ep.velocities[t_back]),
                      t_back - t_out)
    cells = cfg.cell_centers().reshape(-1, 2)
    x0, x1, y0, y1 = cfg.area_bounds()
    outside = ~((cells[:, 0] >= x0) & (cells[:, 0] <= x1))
    n = np.zeros(len(cells))
    for p in poses:
        n += geometry.visible(p[:2], p[2], cells, cfg.assumed_fov, cfg.assumed_view_range, cfg.wall_array()) & outside
    cone = geometry.visible(ep.poses[t_back, :2], ep.poses[t_back, 2], cells, cfg.assumed_fov,
                            cfg.assumed_view_range, cfg.wall_array())
    pd = model.settings.p_detect
    q = 1 - (1 - pd * cone) * (1 - pd) ** n
    w = model.w[t_back].numpy()[:, :-1] * model._g[t_back].numpy()[:, :-1]
    w = w / np.where(w.sum(1, keepdims=True) > 0, w.sum(1, keepdims=True), 1)
    np.testing.assert_allclose(model.pi[t_back].numpy(), (w * q).sum(1), atol=1e-12)
    np.testing.assert_array_equal(ev.away_looks[t_back].numpy(), n)


def _change(post, ep, f=2):
    """How much the attributed knowledge of fruit ``f`` moves over the excursion: from the last
    step seen before the actor leaves to the first step it is seen again."""
    ins = ep.flags("observer_sees_actor")
    t_out = int(np.flatnonzero(ins[:-1] & ~ins[1:])[0])
    t_back = int(np.flatnonzero(~ins[:-1] & ins[1:])[0]) + 1
    return float(post.p_known[t_back, f] - post.p_known[t_out, f])


@pytest.mark.parametrize("perspective", ["btom", "publicself"])
def test_excursions_change_the_far_fruits_attributed_knowledge_by_where_the_actor_could_look(perspective):
    """The issue's case: backing out facing away and returning at once moves the far pear's
    attributed knowledge by less than 0.02 under the "looked" rule (more under "side", which
    gives every unknown fruit on that side one chance); a long excursion facing it by more than 0.3."""
    eng = inference.SIS(exact_states=0, particles=2000, max_particles=2000, seed=0, draws=0)
    short, long_ = back_out_and_return(), long_excursion_facing()
    out = {}
    for rule in ("side", "looked"):
        spec = models.make(perspective, belief="probabilistic", likelihood=H, away_rule=rule)
        out[rule] = (_change(inference.infer(short, spec, eng), short), _change(inference.infer(long_, spec, eng), long_))
    assert abs(out["looked"][0]) < 0.02, out
    assert out["looked"][1] > 0.3, out
    assert out["side"][0] > 0.1, out  # what the rule of one chance per side gave
