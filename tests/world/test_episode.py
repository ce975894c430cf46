import json

import numpy as np
import pytest

import ppl_publicself as pp
from ppl_publicself import EpisodeError, WorldConfig
from ppl_publicself.policies import RandomPolicy
from ppl_publicself.world import Episode, episode_schema, random_scenario, replay, rollout


@pytest.fixture
def episode():
    return rollout(RandomPolicy(), random_scenario(11), seed=11)


def test_schema_ships_with_the_package():
    s = episode_schema()
    assert s["title"] == "ppl-publicself episode" and "steps" in s["required"]


def test_round_trip_and_replay_exact(tmp_path, episode):
    path = tmp_path / "ep.json"
    episode.save(path)
    loaded = Episode.load(path)
    assert loaded.to_dict() == episode.to_dict()
    again = replay(loaded.scenario, loaded.actions, loaded.config, target=loaded.target)
    assert np.array_equal(again.poses, episode.poses)  # bit-exact
    assert np.array_equal(again.velocities, episode.velocities)
    assert again.poses.tobytes() == episode.poses.tobytes()
    assert len(episode.steps) == len(episode.actions) + 1


def test_counterfactual_replay_in_edited_scenario(episode):
    moved = episode.scenario.with_fruit(0, cell=next((r, c) for r in range(7) for c in range(25)
                                                        if (r, c) not in {f.cell for f in episode.scenario.fruits}
                                                        and (r, c) != episode.scenario.actor_cell))
    cf = replay(moved, episode.actions, episode.config)
    n = len(cf.actions)
    assert cf.poses[: n + 1].shape[0] == n + 1
    assert cf.scenario.fruits[0] != episode.scenario.fruits[0]


def _write(tmp_path, d):
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(d))
    return p


def _expect(tmp_path, d, field, *words):
    with pytest.raises(EpisodeError) as info:
        Episode.load(_write(tmp_path, d))
    msg = str(info.value)
    assert info.value.field == field, msg
    assert "bad.json" in msg
    for w in words:
        assert w in msg, msg


def test_action_outside_range(tmp_path, episode):
    d = episode.to_dict()
    d["actions"][2] = 7
    _expect(tmp_path, d, "actions[2]", "7", "0..4")


def test_poses_that_do_not_match_the_actions(tmp_path, episode):
    d = episode.to_dict()
    d["steps"][3]["x"] += 1e-9
    _expect(tmp_path, d, "steps[3].x", "does not match the replay")
    d = episode.to_dict()
    d["actions"][0] = (d["actions"][0] + 1) % 5
    with pytest.raises(EpisodeError, match="does not match the replay"):
        Episode.load(_write(tmp_path, d))


def test_structural_errors(tmp_path, episode):
    d = episode.to_dict()
    del d["steps"][0]["vx"]
    _expect(tmp_path, d, "steps[0].vx", "missing")
    d = episode.to_dict()
    d["format"] = "something-else"
    _expect(tmp_path, d, "format", "ppl-publicself-episode")
    d = episode.to_dict()
    d["steps"] = d["steps"][:-1]
    _expect(tmp_path, d, "steps", f"{len(d['actions']) + 1}")
    d = episode.to_dict()
    d["scenario"]["fruits"][0]["kind"] = "banana"
    _expect(tmp_path, d, "scenario.fruits[0].kind", "banana")
    d = episode.to_dict()
    d["world"]["fov_deg"] = -3
    _expect(tmp_path, d, "world.fov_deg", "-3")


def test_episode_from_other_world_settings_is_refused(tmp_path, episode):
    path = tmp_path / "ep.json"
    episode.save(path)
    with pytest.raises(EpisodeError, match="world.fov_deg.*other world settings"):
        Episode.load(path, config=WorldConfig(fov_deg=60))


def test_nothing_half_written(tmp_path, episode):
    path = tmp_path / "ep.json"
    episode.meta["oops"] = object()  # not JSON-serialisable: the write fails midway
    with pytest.raises(TypeError):
        episode.save(path)
    assert list(tmp_path.iterdir()) == []
