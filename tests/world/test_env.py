import json
import math

import gymnasium as gym
import numpy as np
import pytest

import ppl_publicself as pp
from ppl_publicself import InputError, WorldConfig
from ppl_publicself.policies import RandomPolicy
from ppl_publicself.world import Scenario, Simulator, random_scenario, rollout
from ppl_publicself.world.config import BACKWARD, FORWARD, NOOP, TURN_CCW, TURN_CW


def straight_scenario(heading=0.0, actor=(3, 2)):
    """An apple 4 cells ahead of an actor facing right; the rest far away."""
    return Scenario.from_dict({
        "fruits": [{"kind": "apple", "cell": [actor[0], actor[1] + 4]}, {"kind": "apple", "cell": [0, 24]},
                   {"kind": "pear", "cell": [6, 24]}, {"kind": "pear", "cell": [6, 0]}],
        "actor": {"cell": list(actor), "heading_deg": heading},
    })


def test_registered_on_import_and_gymnasium_checker_passes():
    from gymnasium.utils.env_checker import check_env

    env = gym.make(pp.ENV_ID)
    check_env(env.unwrapped)
    check_env(gym.make(pp.ENV_ID, target="pear", config=WorldConfig(walls=(((12, 0), (12, 4)),))).unwrapped)
    env.close()


def test_registration_carries_gymnasiums_time_limit_at_the_worlds_step_limit():
    """gym.make wraps the environment in TimeLimit (spec.max_episode_steps); an episode that
    touches nothing is truncated by it at the same step as by the world's own limit."""
    from gymnasium.wrappers import TimeLimit

    env = gym.make(pp.ENV_ID, max_steps=12, max_episode_steps=12)
    assert gym.spec(pp.ENV_ID).max_episode_steps == WorldConfig().max_steps
    assert env.spec.max_episode_steps == 12
    wrapper = env
    while not isinstance(wrapper, TimeLimit):
        wrapper = wrapper.env
    env.reset(seed=0)
    for t in range(12):
        _, _, terminated, truncated, _ = env.step(4)  # noop: the actor stays where it is
        if terminated:
            break
    assert not terminated and truncated and t == 11
    env.close()


def test_stable_baselines3_checker_passes():
    from stable_baselines3.common.env_checker import check_env

    check_env(pp.FruitFieldEnv(), warn=True)  # warnings are errors in this test suite


def test_observation_is_the_flattened_strip():
    env = pp.FruitFieldEnv()
    obs, info = env.reset(seed=0)
    assert obs.shape == (4 * 64,) and obs.dtype == np.float32
    strip = obs.reshape(4, 64)
    assert np.all(strip[:3].sum(0) <= 1)  # one class per ray at most
    assert set(info) >= {"pose", "velocity", "memory", "actor_sees", "observer_sees_actor", "observer_sees_fruit",
                         "attributed_sees", "fruit_xy", "fruit_kinds", "touched", "t"}


def test_same_seed_same_episode_bit_for_bit():
    def run(seed):
        sc = random_scenario(seed)
        return json.dumps(rollout(RandomPolicy(), sc, seed=seed).to_dict())

    assert run(5) == run(5)
    assert run(5) != run(6)
    env1, env2 = pp.FruitFieldEnv(), pp.FruitFieldEnv()
    o1, _ = env1.reset(seed=3)
    o2, _ = env2.reset(seed=3)
    assert o1.tobytes() == o2.tobytes()


def test_ten_thousand_random_steps_stay_inside_the_walls():
    cfg = WorldConfig()
    env = pp.FruitFieldEnv(config=cfg)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    worst, episodes = 0.0, 0
    for _ in range(10_000):
        # biased toward moving forward, so the actor reaches walls at speed
        a = int(rng.choice(5, p=[0.6, 0.05, 0.15, 0.15, 0.05]))
        _, _, term, trunc, info = env.step(a)
        x, y, _ = info["pose"]
        assert 0 < x < cfg.cols and 0 < y < cfg.rows, (x, y)
        worst = max(worst, cfg.actor_radius - min(x, y, cfg.cols - x, cfg.rows - y))
        if term or trunc:
            env.reset()
            episodes += 1
    # the body never sinks into a wall by more than 0.05 cells (one substep of travel)
    assert worst < 0.05
    assert worst > 0.0  # the walls were actually reached
    assert episodes > 10


def test_dynamics_speed_inertia_and_turning():
    sim = Simulator(straight_scenario(actor=(3, 2), heading=90))
    vs = []
    for _ in range(3):
        sim.step(FORWARD)
        vs.append(sim.velocity[1])
    assert vs == pytest.approx([0.5, 0.75, 0.875], abs=1e-9)  # inertia 0.5, top speed 1 cell per step
    sim.step(NOOP)
    assert sim.velocity[1] == pytest.approx(0.4375, abs=1e-9)
    h0 = sim.heading
    sim.step(TURN_CW)
    assert sim.heading == pytest.approx(h0 - math.radians(22.5))
    sim.step(TURN_CCW)
    sim.step(TURN_CCW)
    assert sim.heading == pytest.approx(h0 + math.radians(22.5))
    sim2 = Simulator(straight_scenario(actor=(3, 2), heading=90))
    sim2.step(BACKWARD)
    assert sim2.velocity[1] == pytest.approx(-0.25, abs=1e-9)


def test_a_competent_agent_crosses_the_field_in_a_few_dozen_steps():
    sc = Scenario.from_dict({
        "fruits": [{"kind": "apple", "cell": [0, 0]}, {"kind": "apple", "cell": [0, 1]},
                   {"kind": "pear", "cell": [6, 0]}, {"kind": "pear", "cell": [6, 1]}],
        "actor": {"cell": [3, 0], "heading_deg": 0},
    })
    sim = Simulator(sc)
    n = 0
    while sim.position[0] < 24.5 - 0.5:
        sim.step(FORWARD)
        n += 1
    assert 20 <= n <= 40


@pytest.mark.parametrize("target, expected", [("apple", 1.5), ("pear", -1.5)])
def test_rewards_and_termination(target, expected):
    env = pp.FruitFieldEnv(target=target, scenario=straight_scenario())
    env.reset(seed=0)
    rewards, term = [], False
    while not term:
        _, r, term, trunc, info = env.step(FORWARD)
        assert not trunc
        rewards.append(r)
    assert rewards[-1] == expected and all(r == -0.002 for r in rewards[:-1])
    assert info["touched"] == 0 and 3 <= len(rewards) <= 6


def test_step_limit_truncates():
    env = pp.FruitFieldEnv(scenario=straight_scenario(), max_steps=5)
    env.reset(seed=0)
    for i in range(5):
        _, _, term, trunc, _ = env.step(NOOP)
    assert trunc and not term


def test_memory_keeps_what_the_actor_has_seen():
    # facing up, the apple to the right is not seen; after four clockwise turns (90 deg) it is
    env = pp.FruitFieldEnv(scenario=straight_scenario(heading=90))
    _, info = env.reset(seed=0)
    assert not info["memory"][0]
    for _ in range(4):
        _, _, _, _, info = env.step(TURN_CW)
    assert info["actor_sees"][0] and info["memory"][0]
    for _ in range(8):
        _, _, _, _, info = env.step(TURN_CCW)
    assert not info["actor_sees"][0] and info["memory"][0]


def test_observer_sees_actor_only_inside_its_area():
    sc = straight_scenario(actor=(3, 5))  # x = 5.5, left of the area; apple at col 9 (inside)
    env = pp.FruitFieldEnv(scenario=sc)
    _, info = env.reset(seed=0)
    assert not info["observer_sees_actor"] and info["observer_sees_fruit"].tolist() == [True, False, False, False]
    assert info["actor_sees"][0] and not info["attributed_sees"][0]  # the observer cannot see the actor see it
    while not info["observer_sees_actor"]:
        _, _, term, _, info = env.step(FORWARD)
        assert not term
    assert info["attributed_sees"][0]


def test_assumed_cone_is_separate_from_the_true_one():
    cfg = WorldConfig(assumed_fov_deg=10.0)
    sc = Scenario.from_dict({
        "fruits": [{"kind": "apple", "cell": [5, 12]}, {"kind": "apple", "cell": [0, 24]},
                   {"kind": "pear", "cell": [6, 24]}, {"kind": "pear", "cell": [6, 0]}],
        "actor": {"cell": [3, 10], "heading_deg": 0},
    })
    sim = Simulator(sc, cfg)
    v = sim.visibility()
    assert v.actor_sees[0] and v.observer_sees_actor and not v.attributed_sees[0]
    assert Simulator(sc).visibility().attributed_sees[0]


def test_interior_wall_blocks_the_view():
    sc = straight_scenario(actor=(3, 2))
    assert Simulator(sc).visibility().actor_sees[0]
    walled = WorldConfig(walls=(((4, 2), (4, 5)),))
    assert not Simulator(sc, walled).visibility().actor_sees[0]


def test_bad_action_and_target():
    env = pp.FruitFieldEnv()
    env.reset(seed=0)
    with pytest.raises(InputError, match="action = 5"):
        env.step(5)
    with pytest.raises(InputError, match="target = 'banana'"):
        pp.FruitFieldEnv(target="banana")


def test_render_rgb_array():
    env = pp.FruitFieldEnv(render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.dtype == np.uint8 and img.shape == (7 * 24 + 4, 25 * 24 + 4, 3)
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 5
