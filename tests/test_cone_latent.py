"""The observer unsure of the actor's view cone (a static latent, averaged over by evidence)."""

from __future__ import annotations

import numpy as np
import pytest

from ppl_publicself import inference, models
from ppl_publicself.errors import InputError
from ppl_publicself.paper.cone import FOVS, cone_latent, with_assumed_fov
from ppl_publicself.paper.episodes import shipped_episode


@pytest.fixture(scope="module")
def blind():
    return shipped_episode("blind_pi_a")


def test_one_angle_is_the_plain_model(blind):
    """An identity: a point prior on the world's own 90 degrees gives the model's posterior."""
    plain = inference.infer(blind, models.make("btom", belief="probabilistic"), inference.Enumeration(draws=0))
    for fovs, prior in (((90.0,), None), (FOVS, [0.0, 1.0, 0.0, 0.0])):
        r = cone_latent(blind, "btom", fovs=fovs, prior=prior)
        np.testing.assert_allclose(r["p_pear"], plain.p_pear, atol=1e-12)
        assert (r["se"] == 0).all()


def test_replay_keeps_the_poses(blind):
    wide = with_assumed_fov(blind, 180.0)
    assert wide.actions == blind.actions and wide.poses.tobytes() == blind.poses.tobytes()
    assert wide.config.assumed_fov_deg == 180.0


def test_causal_over_prefixes(blind):
    """P(pear) and P(angle) at step t use nothing after t: each prefix's last answer is the
    whole episode's at that step."""
    full = cone_latent(blind, "btom")
    for n in (2, 5, 9):
        pre = cone_latent(blind.prefix(n), "btom")
        assert abs(pre["p_pear"][-1] - full["p_pear"][n - 1]) < 1e-12
        np.testing.assert_allclose(pre["p_fov"][-1], full["p_fov"][n - 1], atol=1e-12)
    assert np.allclose(full["p_fov"].sum(1), 1.0)


def test_sis_mixture_within_its_errors_of_exact(blind):
    """The approximate mixture (SIS per angle, three seeds, the seeds' spread as its error) against
    the exact one, at every step: within 3 errors + 0.01."""
    exact = cone_latent(blind, "btom")
    approx = cone_latent(blind, "btom", engine=inference.SIS(exact_states=0, draws=0, particles=500), seeds=(0, 1, 2))
    gap = np.abs(approx["p_pear"] - exact["p_pear"])
    assert (gap <= 3 * approx["se"] + 0.01).all(), (gap.max(), approx["se"])


def test_refusals(blind):
    with pytest.raises(InputError, match="fovs"):
        cone_latent(blind, "btom", fovs=(0.0,))
    with pytest.raises(InputError, match="prior"):
        cone_latent(blind, "btom", prior=[1.0, 0.0])
    with pytest.raises(InputError, match="prior"):
        cone_latent(blind, "btom", prior=[0.0, 0.0, 0.0, 0.0])
    with pytest.raises(InputError, match="seeds"):
        cone_latent(blind, "btom", engine=inference.SIS(exact_states=0, draws=0), seeds=(0,))
