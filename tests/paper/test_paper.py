"""The paper's reproduction: shipped episodes, their search, the report and the study."""

import json

import numpy as np
import pytest

from ppl_publicself.paper import episodes as E


@pytest.mark.parametrize("name", list(E.SHIPPED))
def test_shipped_episode_reproduces_from_its_seed_and_meets_its_criterion(name):
    kind, policy = E.SHIPPED[name]
    ep = E.shipped_episode(name)
    assert ep.policy == policy and E.meets(ep, kind)
    again = E.rollout_seed(policy, ep.seed)
    assert again.actions == ep.actions
    np.testing.assert_array_equal(again.poses, ep.poses)


@pytest.mark.parametrize("name", list(E.SHIPPED))
def test_search_finds_the_shipped_seed(name):
    kind, policy = E.SHIPPED[name]
    extra = E.paper_episode3 if name == "blind_pi_a" else None
    found = E.search(kind, policy, extra=extra, limit=E.shipped_episode(name).seed + 1)
    assert found.seed == E.shipped_episode(name).seed


def test_blind_pi_a_is_the_paper_episode_3_situation():
    assert E.paper_episode3(E.shipped_episode("blind_pi_a"))


def test_criteria_reject_what_they_should():
    simple = E.shipped_episode("simple_pi_a")
    assert not E.meets(simple, "blind")  # its target is in the observer's area
    from ppl_publicself import InputError

    with pytest.raises(InputError, match="type = 'odd'"):
        E.meets(simple, "odd")


def test_reproduce_writes_report_figures_and_claims(tmp_path):
    from ppl_publicself.paper.reproduce import reproduce

    res = reproduce(tmp_path, particles=100, progress=False, study_table="| a |\n|---|\n| 1 |")
    for f in ("report.md", "report.html", "claims.json"):
        assert (tmp_path / f).is_file()
    for name in E.SHIPPED:
        assert (tmp_path / "figures" / f"{name}.png").is_file()
    claims = json.loads((tmp_path / "claims.json").read_text())
    assert claims == json.loads(json.dumps(res["claims"]))
    assert {"claim", "episode", "measured", "holds", "note"} <= set(claims[0])
    text = (tmp_path / "report.md").read_text()
    assert "| claim |" in text and "Simulated-observer study" in text
    assert "<table>" in (tmp_path / "report.html").read_text()


def test_tiny_study(tmp_path):
    from ppl_publicself.paper.study import run_study

    res = run_study(per_type=2, particles=50, out=tmp_path, progress=False)
    assert len(res["rows"]) == 6 and all(r["episodes"] == 2 for r in res["rows"])
    assert (tmp_path / "study.csv").is_file() and (tmp_path / "study.png").is_file()
