"""The legible actor (PublicSelf in the actor's loop) and its study."""

from __future__ import annotations

import json
import math

import pytest

from ppl_publicself import inference, models
from ppl_publicself.errors import InputError
from ppl_publicself.policies import RandomPolicy, load_actor
from ppl_publicself.policies.legible import LegibleActor
from ppl_publicself.world import WorldConfig, random_scenario, rollout

CFG = WorldConfig()


def _legible(target, **kw):
    base = load_actor("pi_a" if target == "apple" else "pi_p", target=target, config=CFG)
    return LegibleActor(base, target, **kw)


@pytest.mark.parametrize("seed", [1, 4])
def test_weight_zero_is_the_base_policy_bit_for_bit(seed):
    """An identity (weight 0 adds nothing to the base's log-probabilities), checked because the
    actor draws from a generator of its own: the same seed must give the base's very rollout."""
    target = "apple" if seed % 2 == 0 else "pear"
    sc = random_scenario(seed, CFG)
    base = rollout(load_actor("pi_a" if target == "apple" else "pi_p", target=target), sc, CFG, target=target, seed=seed)
    leg = rollout(_legible(target, weight=0.0), sc, CFG, target=target, seed=seed)
    assert leg.actions == base.actions and leg.poses.tobytes() == base.poses.tobytes()


def test_look_ahead_matches_the_world_and_the_model():
    """What the actor expected of the action it took is what the episode then shows: at every step
    where it looked ahead, its expected P(true) of the action taken equals PublicSelf's posterior on
    the recorded episode after that action (the replayed physics is the world's, and only the
    history up to the step enters)."""
    actor = _legible("apple", weight=4.0)
    ep = rollout(actor, random_scenario(4, CFG), CFG, target="apple", seed=4)
    looked = [r for r in actor.trace if r["p_true"][0] is not None]
    assert looked, "scenario 4 has the actor in the observer's sight from step 0"
    spec = models.make("publicself")
    post = inference.infer(ep, spec, inference.Enumeration(draws=0))
    for r in looked:
        t = r["t"]
        if t + 1 < len(ep):  # the prefix's last posterior is the whole episode's at t (causal)
            expect = float(inference.infer(ep.prefix(t + 1), spec, inference.Enumeration(draws=0)).p_apple[-1])
            assert math.isclose(float(post.p_apple[t]), expect, abs_tol=1e-12)
        assert math.isclose(r["p_true"][r["action"]], float(post.p_apple[t]), abs_tol=1e-12)


def test_a_large_weight_takes_the_most_legible_action():
    actor = _legible("apple", weight=1e4, greedy=True)
    rollout(actor, random_scenario(4, CFG), CFG, target="apple", seed=4)
    first = actor.trace[0]
    p = first["p_true"]
    assert max(p) - min(p) > 0.5  # the actions differ in what they tell the observer here
    assert first["action"] == max(range(5), key=lambda a: p[a])


def test_unseen_steps_do_not_look_ahead():
    """Where no action brings the actor into the observer's sight, the observer cannot tell the
    actions apart: no inference, the base policy's choice."""
    actor = _legible("pear", weight=4.0)
    ep = rollout(actor, random_scenario(3, CFG), CFG, target="pear", seed=3)
    seen = ep.flags("observer_sees_actor")
    for r in actor.trace:
        if not seen[r["t"]] and not seen[r["t"] + 1]:
            assert r["p_true"] == [None] * 5


def test_refusals():
    with pytest.raises(InputError, match="action_log_probs"):
        LegibleActor(RandomPolicy(), "apple")
    with pytest.raises(InputError, match="weight"):
        _legible("apple", weight=-1.0)
    with pytest.raises(InputError, match="intention"):
        _legible("plum")
    with pytest.raises(InputError, match="target"):
        rollout(_legible("apple"), random_scenario(0, CFG), CFG, target="pear", seed=0)
    with pytest.raises(InputError, match="rollout"):
        _legible("apple").attributed(0)


def test_cli_simulate_legible(tmp_path, capsys):
    from ppl_publicself.cli import main

    out = tmp_path / "ep.json"
    assert main(["simulate", "--seed", "4", "--policy", "legible", "--out", str(out)]) == 0
    ep = json.loads(out.read_text())
    assert ep["policy"] == "legible_pi_a" and ep["target"] == "apple"
    assert main(["simulate", "--seed", "4", "--policy", "pi_a", "--legibility", "2", "--out", str(tmp_path / "x.json")]) == 2
    assert "--legibility" in capsys.readouterr().err
    assert not (tmp_path / "x.json").exists()


def test_study_rows_and_summary():
    from ppl_publicself.paper.legible import legibility_study, summarise

    rows = legibility_study([3, 4], progress=False)
    assert [(r["seed"], r["actor"]) for r in rows] == [(3, "base"), (3, "legible"), (4, "base"), (4, "legible")]
    for r in rows:
        assert 0.0 <= r["p_true_25"] <= 1.0 and r["length"] >= 1
    s = {(x["scenarios"], x["measure"]): x for x in summarise(rows)}
    d = s[("all", "p_true_25")]
    by = {(r["seed"], r["actor"]): r for r in rows}
    want = sum(by[(k, "legible")]["p_true_25"] - by[(k, "base")]["p_true_25"] for k in (3, 4)) / 2
    assert math.isclose(d["difference"][0], want, abs_tol=1e-12)
    assert d["difference"][1] <= d["difference"][0] <= d["difference"][2]
