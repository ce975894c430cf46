import json

import numpy as np
import pytest

from ppl_publicself import ScenarioError, WorldConfig
from ppl_publicself.world import Scenario, random_scenario


def test_minimal_form_is_accepted(minimal_scenario_dict):
    sc = Scenario.from_dict(minimal_scenario_dict)
    assert [f.kind for f in sc.fruits] == ["apple", "apple", "pear", "pear"]
    assert sc.actor_cell == (3, 8) and sc.heading_deg == 90.0
    assert sc.fruit_xy()[0].tolist() == [12.5, 3.5]  # cell (row 3, col 12) -> x = 12.5, y = 3.5
    assert Scenario.from_dict(sc.to_dict()) == sc


def test_optional_fields_are_kept(minimal_scenario_dict):
    d = dict(minimal_scenario_dict, name="episode-3", observer_area={"cols": [5, 19]}, note="hand-made")
    sc = Scenario.from_dict(d)
    assert sc.world_config().area_bounds() == (5.0, 20.0, 0.0, 7.0)
    assert sc.to_dict()["note"] == "hand-made" and sc.name == "episode-3"


def test_random_scenario_is_seeded_and_valid():
    a, b, c = random_scenario(7), random_scenario(7), random_scenario(8)
    assert a == b and a != c
    for seed in range(200):
        sc = random_scenario(seed)
        Scenario.from_dict(sc.to_dict())  # valid: distinct cells, right counts
    small = random_scenario(3, WorldConfig.small())
    assert len(small.fruits) == 2


def test_load_and_swapped(tmp_path, minimal_scenario_dict):
    path = tmp_path / "s.json"
    path.write_text(json.dumps(minimal_scenario_dict))
    sc = Scenario.load(path)
    assert [f.kind for f in sc.swapped().fruits] == ["pear", "pear", "apple", "apple"]
    moved = sc.with_fruit(0, cell=(0, 0))
    assert moved.fruits[0].cell == (0, 0) and sc.fruits[0].cell == (3, 12)


def _bad(d, field, *words):
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict(d)
    msg = str(info.value)
    assert info.value.field == field, msg
    assert field in msg
    for w in words:
        assert w in msg, msg
    return msg


def test_wrong_fruit_count(minimal_scenario_dict):
    d = dict(minimal_scenario_dict, fruits=minimal_scenario_dict["fruits"][:3])
    _bad(d, "fruits", "3 entries", "exactly 4")


def test_wrong_mix_of_kinds(minimal_scenario_dict):
    d = json.loads(json.dumps(minimal_scenario_dict))
    d["fruits"][2]["kind"] = "apple"
    _bad(d, "fruits", "3 apple", "2 apple(s) and 2 pear(s)")


def test_unknown_kind(minimal_scenario_dict):
    d = json.loads(json.dumps(minimal_scenario_dict))
    d["fruits"][1]["kind"] = "banana"
    _bad(d, "fruits[1].kind", "'banana'", "'apple' or 'pear'")


@pytest.mark.parametrize("cell", [[7, 0], [0, 25], [-1, 3]])
def test_cell_off_the_grid(minimal_scenario_dict, cell):
    d = json.loads(json.dumps(minimal_scenario_dict))
    d["fruits"][3]["cell"] = cell
    _bad(d, "fruits[3].cell", str(cell), "row must be 0..6", "col 0..24")


def test_cell_not_a_pair(minimal_scenario_dict):
    d = json.loads(json.dumps(minimal_scenario_dict))
    d["actor"]["cell"] = [1.5, 2]
    _bad(d, "actor.cell", "[row, col]")


def test_two_objects_in_one_cell(minimal_scenario_dict):
    d = json.loads(json.dumps(minimal_scenario_dict))
    d["fruits"][1]["cell"] = [3, 12]
    _bad(d, "fruits[1].cell", "two objects in one cell", "fruits[0]")
    d = json.loads(json.dumps(minimal_scenario_dict))
    d["actor"]["cell"] = [1, 20]
    _bad(d, "actor.cell", "two objects in one cell", "fruits[2]")


@pytest.mark.parametrize("heading", ["north", None, True, float("nan"), [90]])
def test_heading_not_a_number(minimal_scenario_dict, heading):
    d = json.loads(json.dumps(minimal_scenario_dict))
    d["actor"]["heading_deg"] = heading
    _bad(d, "actor.heading_deg", "number of degrees")


def test_missing_parts_and_bad_area(minimal_scenario_dict):
    _bad({"fruits": minimal_scenario_dict["fruits"]}, "actor", "missing")
    d = dict(minimal_scenario_dict, observer_area={"cols": [20, 30]})
    _bad(d, "observer_area.cols", "[20, 30]", "<= 24")


def test_not_json_names_the_file(tmp_path):
    p = tmp_path / "broken.json"
    p.write_text("{ fruits: ")
    with pytest.raises(ScenarioError) as info:
        Scenario.load(p)
    assert "broken.json" in str(info.value) and "not valid JSON" in str(info.value)


def test_world_config_errors_name_the_setting():
    from ppl_publicself import ConfigError

    with pytest.raises(ConfigError, match="fov_deg = 0"):
        WorldConfig(fov_deg=0)
    with pytest.raises(ConfigError, match=r"walls\[0\]"):
        WorldConfig(walls=(((1.5, 0), (1.5, 3)),))
    with pytest.raises(ConfigError, match="world.speeed"):
        WorldConfig.from_dict({"speeed": 1})
    assert WorldConfig.from_dict(WorldConfig(walls=(((12, 0), (12, 4)),)).to_dict()) == WorldConfig(walls=(((12, 0), (12, 4)),))
    assert np.array_equal(WorldConfig().cell_centers()[0], [0.5, 0.5])
