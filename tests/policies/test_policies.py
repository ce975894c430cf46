"""Belief features, the shipped checkpoints, the heuristic, training and evaluation."""

import json

import numpy as np
import pytest
import torch

from ppl_publicself import InputError, WorldConfig, random_scenario
from ppl_publicself.policies import (BeliefActor, CheckpointError, HeuristicLikelihood, MetaLikelihood, evaluate,
                                     feature_dim, feature_names, load_actor, load_checkpoint, phi,
                                     shipped_checkpoint)


def random_beliefs(n, seed=0):
    g = torch.Generator().manual_seed(seed)
    pose = torch.stack([torch.rand(n, generator=g) * 25, torch.rand(n, generator=g) * 7,
                        (torch.rand(n, generator=g) - 0.5) * 2 * torch.pi], -1)
    vel = torch.randn(n, 2, generator=g) * 0.5
    xy = torch.rand(n, 4, 2, generator=g) * torch.tensor([25.0, 7.0])
    known = torch.rand(n, 4, generator=g) < 0.5
    kinds = torch.tensor([0, 0, 1, 1])
    return pose, vel, xy, kinds, known


def test_phi_is_batched_and_agrees_between_numpy_and_torch():
    pose, vel, xy, kinds, known = random_beliefs(500)
    f = phi(pose, vel, (xy, kinds, known), 0)
    assert f.shape == (500, feature_dim()) and len(feature_names()) == feature_dim()
    g = phi(pose.numpy(), vel.numpy(), (xy.numpy(), kinds.numpy(), known.numpy()), 0)
    np.testing.assert_allclose(f.numpy(), g, atol=1e-6)
    one = phi(pose[3], vel[3], (xy[3], kinds, known[3]), 0)
    torch.testing.assert_close(one, f[3])
    both = phi(pose, vel, (xy, kinds, known), torch.tensor([[0], [1]]))
    assert both.shape == (2, 500, feature_dim())


def test_phi_masks_unknown_fruits():
    pose, vel, xy, kinds, known = random_beliefs(200, seed=1)
    moved = xy.clone()
    moved[~known] += 3.0
    torch.testing.assert_close(phi(pose, vel, (xy, kinds, known), 1), phi(pose, vel, (moved, kinds, known), 1))
    # and a known fruit does move the features
    k2 = known.clone()
    k2[:, 0] = True
    m2 = xy.clone()
    m2[:, 0] += 1.0
    assert not torch.equal(phi(pose, vel, (xy, kinds, k2), 0), phi(pose, vel, (m2, kinds, k2), 0))


def test_swap_identity_holds_exactly_for_the_shipped_pi_meta():
    lik = MetaLikelihood()
    pose, vel, xy, kinds, known = random_beliefs(5000, seed=2)
    a = lik(phi(pose, vel, (xy, kinds, known), 1))
    b = lik(phi(pose, vel, (xy, 1 - kinds, known), 0))
    assert torch.equal(a, b)
    # not vacuous: the intention matters
    c = lik(phi(pose, vel, (xy, kinds, known), 0))
    assert (a - c).abs().max() > 0.1


def test_log_probs_in_blocks_are_the_bits_of_one_pass_over_all_rows(monkeypatch):
    """``log_probs`` runs the network over blocks of rows; on sizes around the block boundaries
    (where an uneven split would leave a block of 1 to 3 rows, which the BLAS computes by another
    kernel with other bits) and on seeded random sizes it gives the bits of one pass over all rows,
    and (4 rows or more) of the same rows in another leading layout."""
    from ppl_publicself.policies import networks

    monkeypatch.setattr(networks, "_BLOCK_ROWS", 64)  # many blocks on small inputs
    net = MetaLikelihood().net
    g = torch.Generator().manual_seed(3)
    sizes = [0, 1, 2, 3, 4, 63, 64, 65, 66, 67, 127, 128, 129, 130, 131, 193, 257]
    sizes += torch.randint(5, 3000, (20,), generator=g).tolist()
    for n in sizes:
        x = torch.randn(n, net.obs_dim, generator=g)
        with torch.no_grad():
            z = net._logits(x)  # one pass over all rows
        assert torch.equal(net.log_probs(x), z - torch.logsumexp(z, -1, keepdim=True)), n
        if n >= 4:  # (a matrix of 1 to 3 rows has its own bits, in one pass too)
            assert torch.equal(net.log_probs(x.expand(2, n, -1))[1], net.log_probs(x)), n
    # not vacuous: blocks of 1 to 3 rows do give other bits here (why the blocks are even)
    x = torch.randn(4096, net.obs_dim, generator=g)
    with torch.no_grad():
        whole = net._logits(x)
        single = torch.cat([net._logits(x[i:i + 1]) for i in range(64)])
    assert not torch.equal(single, whole[:64])


@pytest.mark.parametrize("name", ["pi_meta", "pi_a", "pi_p"])
def test_shipped_checkpoints_give_normalised_deterministic_log_probs(name):
    net = load_checkpoint(shipped_checkpoint(name))
    x = torch.rand(257, net.obs_dim, generator=torch.Generator().manual_seed(0))
    lp = net.log_probs(x)
    assert lp.shape == (257, 5) and not torch.isnan(lp).any()
    torch.testing.assert_close(lp.exp().sum(-1), torch.ones(257), atol=1e-5, rtol=0)
    assert torch.equal(lp, net.log_probs(x))
    assert net.meta["training"]["steps"] > 0 and net.meta["training"]["seed"] is not None


def test_corrupt_or_mismatched_checkpoints_are_refused(tmp_path):
    bad = tmp_path / "broken.pt"
    bad.write_bytes(b"not a checkpoint at all")
    with pytest.raises(CheckpointError, match="broken.pt: checkpoint = 'broken.pt': not a (torch checkpoint|readable torch file)"):
        load_checkpoint(bad)
    torch.save({"weights": 1}, tmp_path / "other.pt")
    with pytest.raises(CheckpointError, match="format = None: not a 'ppl-publicself-policy' checkpoint"):
        load_checkpoint(tmp_path / "other.pt")
    with pytest.raises(CheckpointError, match="role = 'actor': an actor policy on image strips: use it with --policy; here a 'meta'"):
        MetaLikelihood(shipped_checkpoint("pi_a"))
    with pytest.raises(CheckpointError, match="no such file"):
        load_checkpoint(tmp_path / "missing.pt")
    with pytest.raises(InputError, match="features"):
        MetaLikelihood()(torch.zeros(4, 7))


def test_heuristic_likelihood_scores_and_is_a_proper_likelihood():
    h = HeuristicLikelihood(beta=4.0)
    pose, vel, xy, kinds, known = random_beliefs(100)
    lp = h(phi(pose, vel, (xy, kinds, known), 0))
    torch.testing.assert_close(lp.exp().sum(-1), torch.ones(100, dtype=lp.dtype))
    res = evaluate(BeliefActor(h, "apple"), episodes=40, seed=0)
    assert res["success_rate"] >= 0.7, res
    with pytest.raises(InputError, match="beta"):
        HeuristicLikelihood(beta=-1)


def test_shipped_actors_reach_their_targets_on_a_few_scenarios():
    for name, target in (("pi_a", "apple"), ("pi_p", "pear")):
        res = evaluate(load_actor(name), episodes=20, seed=123, target=target)
        assert res["success_rate"] >= 0.7, (name, res)
    res = evaluate(load_actor("pi_meta", target="pear"), episodes=20, seed=123, target="pear")
    assert res["success_rate"] >= 0.7, res


def test_image_actor_stacks_frames_like_stable_baselines3():
    from stable_baselines3.common.vec_env import DummyVecEnv, VecFrameStack

    from ppl_publicself.world import FruitFieldEnv

    actor = load_actor("pi_a")
    sc = random_scenario(4, WorldConfig())
    venv = VecFrameStack(DummyVecEnv([lambda: FruitFieldEnv(scenario=sc)]), actor.frame_stack)
    stacked = venv.reset()
    env = FruitFieldEnv(scenario=sc)
    obs, info = env.reset()
    actor.reset(0)
    for _ in range(6):
        a = actor.act(obs, info)
        np.testing.assert_array_equal(actor._frames._stack, stacked[0])
        stacked, *_ = venv.step(np.array([a]))
        obs, _, term, trunc, info = env.step(a)
        if term or trunc:
            break


def test_tiny_training_run_is_reproducible(tmp_path):
    from ppl_publicself.policies.training import train

    nets = []
    for name in ("a", "b"):
        out = tmp_path / f"{name}.pt"
        train("meta", steps=256, seed=0, out=out, n_envs=2, progress=False, n_steps=128, batch_size=64)
        nets.append(load_checkpoint(out, role="meta", obs_dim=feature_dim()))
        assert (tmp_path / f"{name}.curve.png").exists()  # the learning curve next to the checkpoint
    assert nets[0].meta["training"]["steps"] >= 256
    for k, v in nets[0].state_dict().items():
        assert torch.equal(v, nets[1].state_dict()[k]), k
    lik = MetaLikelihood(tmp_path / "a.pt")
    assert lik(torch.zeros(3, feature_dim())).shape == (3, 5)
    actor = tmp_path / "actor.pt"
    train("actor", intention="pear", steps=128, seed=1, out=actor, n_envs=2, progress=False, n_steps=64,
          batch_size=64, frame_stack=2)
    img = load_actor(str(actor))
    assert img.frame_stack == 2 and img.intention == "pear"


def test_evaluate_cli_json(capsys):
    from ppl_publicself.cli import main

    assert main(["evaluate", "heuristic", "--episodes", "5", "--seed", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"success_rate", "wrong_rate", "timeout_rate", "median_steps"}
    assert main(["evaluate", "nonsense", "--episodes", "5"]) == 2
