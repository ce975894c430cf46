"""Belief feedback, the paper's section 5.2 hopes, on constructed episodes."""

import numpy as np
import pytest

from ppl_publicself.paper.constructed import excursion_right, sweep_past_target
from _episodes import LIK
from ppl_publicself import inference, models


def _logit(p):
    p = np.clip(p, 1e-300, 1 - 1e-16)
    return np.log(p) - np.log1p(-p)


@pytest.mark.parametrize("perspective", ["btom", "publicself"])
def test_glimpsed_target_and_turning_away_is_less_extreme_when_perception_is_uncertain(perspective):
    ep = sweep_past_target()
    att = ep.flags("attributed_sees")
    assert att[:, 0].sum() == 1  # the apple is in the cone for one step, seen by the observer
    det = inference.infer(ep, models.make(perspective, likelihood=LIK), inference.Enumeration())
    prob = inference.infer(ep, models.make(perspective, belief="probabilistic", likelihood=LIK),
                           inference.SIS(exact_states=0, particles=2000, max_particles=2000, seed=0))
    # both lean to 'pear' (turning away from a seen apple), deterministic far more
    assert det.p_apple[-1] < prob.p_apple[-1] < 0.5
    assert np.abs(_logit(det.p_apple)).max() > 3 * np.abs(_logit(prob.p_apple)).max()
    # the probabilistic model doubts that the apple was noticed: turning away pulls the chance
    # that it was noticed below the prior chance p_detect (feedback from the action likelihood)
    p_detect = models.make(perspective, likelihood=LIK).settings.p_detect
    assert det.p_known[-1, 0] == 1.0 and prob.p_known[-1, 0] < p_detect - 0.05


@pytest.mark.parametrize("perspective", ["btom", "publicself"])
def test_coming_back_heading_elsewhere_lowers_a_target_on_that_side(perspective):
    ep = excursion_right()
    inside = ep.flags("observer_sees_actor")[:-1]
    exit_t = int(np.flatnonzero(~inside)[0]) - 1
    back_t = int(np.flatnonzero(inside[exit_t + 1:])[0]) + exit_t + 1
    prob = inference.infer(ep, models.make(perspective, belief="probabilistic", likelihood=LIK),
                           inference.SIS(exact_states=0, particles=8000, max_particles=8000, seed=0))  # 2,000: s.e. ~0.16 at the end
    right = prob.p_kind_side[:, :, 1]  # P(some apple / some pear lies right of the area)
    for k in range(2):
        assert right[-1, k] < right[exit_t, k] - 0.2, (k, right[exit_t, k], right[-1, k])
    assert back_t < len(prob)
