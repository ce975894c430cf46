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


STUDY = "| a |\n|---|\n| 1 |"
PARTICLES = 200


@pytest.fixture(scope="module")
def repro(tmp_path_factory):
    """One run of ``reproduce`` at a small particle count, shared by the tests below (one torch
    thread: the tensors are small and two threads on a busy 2-core machine only contend)."""
    import torch

    from ppl_publicself.paper.reproduce import reproduce

    out = tmp_path_factory.mktemp("reproduction")
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        res = reproduce(out, particles=PARTICLES, progress=False, study_table=STUDY, max_particles=PARTICLES)
    finally:
        torch.set_num_threads(threads)
    return out, res


def _csv(out, name, model):
    import pandas as pd

    return pd.read_csv(out / "posteriors" / f"{name}__{model}.csv")


def _p_true(df, name):
    ep = E.shipped_episode(name)
    return (df.p_apple if ep.target == "apple" else df.p_pear).to_numpy()


def _by(claims, prefix, episode=None):
    found = [c for c in claims if c["claim"].startswith(prefix) and (episode is None or c["episode"] == episode)]
    assert found, (prefix, episode)
    return found


def test_reproduce_writes_report_figures_and_claims(repro):
    out, res = repro
    for f in ("report.md", "report.html", "claims.json"):
        assert (out / f).is_file()
    for name in E.SHIPPED:
        assert (out / "figures" / f"{name}.png").is_file()
        for model in ("publicself_deterministic", "publicself_probabilistic", "btom_deterministic",
                      "btom_probabilistic", "privateself_deterministic"):
            assert "se" in _csv(out, name, model).columns
    claims = json.loads((out / "claims.json").read_text())
    assert claims == json.loads(json.dumps(res["claims"]))
    for c in claims:
        assert {"claim", "episode", "kind", "measured", "holds", "note", "values"} <= set(c)
        assert c["kind"] in ("reproduced", "identity", "observation")
        assert isinstance(c["holds"], bool)
    kinds = [c["kind"] for c in claims]
    assert kinds.count("identity") == 1 and kinds.count("observation") == 1
    # one claim per simple, misleading (two) and blind episode, and the information asymmetry
    assert kinds.count("reproduced") == 2 + 2 * 2 + 2 + 1
    text = (out / "report.md").read_text()
    assert "| claim |" in text and "Simulated-observer study" in text
    assert "<table>" in (out / "report.html").read_text()


def test_report_heading_counts_only_reproduced_claims(repro):
    import re

    out, res = repro
    text = (out / "report.md").read_text()
    m = re.search(r"## Claims \((\d+) of (\d+) reproduced results hold\)", text)
    assert m, text[:2000]
    rep = [c for c in res["claims"] if c["kind"] == "reproduced"]
    assert (int(m.group(1)), int(m.group(2))) == (sum(c["holds"] for c in rep), len(rep))
    assert int(m.group(2)) < len(res["claims"])
    assert res["summary"]["reproduced"] == {"hold": sum(c["holds"] for c in rep), "total": len(rep)}
    # identities are listed in their own table, after the reproduced results
    main, rest = text.split("### The paper's human observation")
    ident = rest.split("### Identities (checks of the code, not evidence)")[1].split("## Episodes")[0]
    for c in res["claims"]:
        if c["kind"] == "identity":
            assert c["claim"] in ident and c["claim"] not in main


def test_probabilistic_claims_report_their_standard_error(repro):
    _, res = repro
    for c in res["claims"]:
        if c["kind"] != "identity" and not c["measured"].startswith("not measur"):
            assert "s.e." in c["measured"], c


def test_simple_and_misleading_claims_agree_with_the_posterior_csvs(repro):
    import re

    out, res = repro
    for name, (kind, _) in E.SHIPPED.items():
        pt = _p_true(_csv(out, name, "publicself_deterministic"), name)
        if kind == "simple":
            (c,) = _by(res["claims"], "simple:", name)
            final = float(re.search(r"final P\(true\) ([0-9.]+)", c["measured"]).group(1))
            assert final == pytest.approx(pt[-1], abs=1e-3)
            assert c["values"]["final"] == pytest.approx(pt[-1], abs=1e-8)
            curve = np.r_[0.5, pt]
            rise = max(curve[min(i + 5, len(curve) - 1)] - curve[i] for i in range(len(curve) - 1))
            assert c["values"]["rise"] == pytest.approx(rise, abs=1e-8)
            assert c["holds"] == bool(pt[-1] >= 0.9 and rise >= 0.3)
        elif kind == "misleading":
            (c,) = _by(res["claims"], "misleading:", name)
            wrong = 1 - pt
            t1 = int(np.argmax(wrong))
            m = re.search(r"peak P\(wrong\) ([0-9.]+) at t=(\d+), later min ([0-9.]+)", c["measured"])
            assert float(m.group(1)) == pytest.approx(wrong[t1], abs=1e-3) and int(m.group(2)) == t1
            assert float(m.group(3)) == pytest.approx(wrong[t1:].min(), abs=1e-3)
            assert c["holds"] == bool(wrong[t1] > 0.5 and wrong[t1] - wrong[t1:].min() >= 0.2)


def test_identity_claim_holds_and_is_recomputed_from_the_csvs(repro):
    out, res = repro
    (c,) = [c for c in res["claims"] if c["kind"] == "identity"]
    assert c["holds"] and c["values"]["max_abs_diff"] < 1e-9
    diff = max(float(np.abs(_csv(out, n, "btom_deterministic").p_apple
                            - _csv(out, n, "publicself_deterministic").p_apple).max()) for n in E.SHIPPED)
    assert diff < 1e-8


def test_blind_claim_exercises_information_asymmetry(repro):
    out, res = repro
    blind = [n for n, (k, _) in E.SHIPPED.items() if k == "blind"]
    for name in blind:
        (c,) = _by(res["claims"], "blind:", name)
        pub = _csv(out, name, "publicself_deterministic").p_apple.to_numpy()
        seeing = _csv(out, name, "btom-allseeing_deterministic").p_apple.to_numpy()
        standard = _csv(out, name, "btom_deterministic").p_apple.to_numpy()
        assert c["values"]["publicself_dev"] == pytest.approx(np.abs(pub - 0.5).max(), abs=1e-8)
        assert c["values"]["all_seeing_dev"] == pytest.approx(np.abs(seeing - 0.5).max(), abs=1e-8)
        assert c["holds"] == bool(np.abs(pub - 0.5).max() <= 0.05 and np.abs(seeing - 0.5).max() > 0.05)
        # the second half can fail: the all-seeing observer is not the standard one
        assert np.abs(seeing - standard).max() > 0.05
        assert np.abs(seeing - 0.5).max() > 0.05


def test_all_seeing_variant_replays_the_actions_with_the_whole_field_in_view():
    from ppl_publicself import inference, models
    from ppl_publicself.paper.reproduce import all_seeing_variant

    ep = E.shipped_episode("blind_pi_p")
    v = all_seeing_variant(ep)
    assert v.actions == ep.actions and v.target == ep.target
    np.testing.assert_array_equal(v.poses, ep.poses)
    np.testing.assert_array_equal(v.flags("actor_sees"), ep.flags("actor_sees"))
    assert v.config.observer_area.cols == (0, ep.config.cols - 1)
    assert v.flags("observer_sees_actor").all() and v.flags("observer_sees_fruit")[0].all()
    assert not ep.flags("observer_sees_fruit")[0].all()
    spec = models.make("btom", belief="deterministic", likelihood="pi_meta")
    std = inference.infer(ep, spec, inference.Enumeration(draws=0)).p_apple
    seeing = inference.infer(v, spec, inference.Enumeration(draws=0)).p_apple
    assert np.abs(std - 0.5).max() <= 0.05 < np.abs(seeing - 0.5).max()


def test_belief_feedback_metric_tells_the_directions_apart():
    from ppl_publicself.paper.reproduce import belief_feedback

    det = np.array([0.5, 0.3, 0.1, 0.6, 1.0])  # misled to P(wrong) 0.9, then recovers
    to_true = np.array([0.5, 0.45, 0.3, 0.8, 1.0])  # misled less, ends at the truth
    to_wrong = 1.0 - to_true  # its mirror image: ends at 0
    # the old metric (mean distance from even odds) cannot tell them apart
    assert np.abs(to_true - 0.5).mean() == pytest.approx(np.abs(to_wrong - 0.5).mean())
    good, bad = belief_feedback(det, to_true, 0.0), belief_feedback(det, to_wrong, 0.0)
    assert good["holds"] and good["softer"] and good["true_side"]
    assert good["peak_wrong_det"] == pytest.approx(0.9) and good["peak_wrong_prob"] == pytest.approx(0.7)
    assert not bad["holds"] and not bad["true_side"] and not bad["softer"]
    # decided on intervals: a large Monte Carlo error makes the same point values fail
    wide = belief_feedback(det, to_true, np.full(5, 0.1))
    assert not wide["holds"] and wide["peak_wrong_prob"] == pytest.approx(1.0)
    assert belief_feedback(det, to_true, np.full(5, 0.1), z=0.0)["holds"]


def test_interval_is_conservative_where_the_error_is_unknown():
    from ppl_publicself.paper.reproduce import interval

    lo, hi = interval([0.5, 0.98, 0.2], [0.01, 0.01, np.nan])
    np.testing.assert_allclose(lo, [0.47, 0.95, 0.0])
    np.testing.assert_allclose(hi, [0.53, 1.0, 1.0])


def test_belief_feedback_claims_are_decided_on_the_csv_intervals(repro):
    from ppl_publicself.paper.reproduce import belief_feedback

    out, res = repro
    for name, (kind, _) in E.SHIPPED.items():
        if kind != "misleading":
            continue
        (c,) = _by(res["claims"], "belief feedback:", name)
        det, prob = _csv(out, name, "publicself_deterministic"), _csv(out, name, "publicself_probabilistic")
        r = belief_feedback(_p_true(det, name), _p_true(prob, name), prob.se.to_numpy(), se_det=det.se.to_numpy())
        assert c["holds"] == r["holds"]
        assert c["values"]["final_true_prob"] == pytest.approx(r["final_true_prob"], abs=1e-6)
        assert c["values"]["peak_wrong_prob"] == pytest.approx(r["peak_wrong_prob"], abs=1e-6)


def test_observation_claim_is_measured_from_its_stated_steps(repro):
    from ppl_publicself.paper.reproduce import heads_right_step

    out, res = repro
    (c,) = [c for c in res["claims"] if c["kind"] == "observation"]
    assert c["episode"] == "blind_pi_a"
    ep = E.shipped_episode("blind_pi_a")
    seen = ep.flags("observer_sees_actor")[: len(ep.actions)]
    t_r = heads_right_step(ep)
    assert seen[t_r] and np.cos(ep.poses[t_r, 2]) > 0.7
    assert not any(seen[t] and np.cos(ep.poses[t, 2]) > 0.7 for t in range(t_r))
    t_l = int(np.flatnonzero(seen)[-1])
    assert (c["values"]["t_right"], c["values"]["t_last"]) == (t_r, t_l)
    b, p = _csv(out, "blind_pi_a", "btom_probabilistic"), _csv(out, "blind_pi_a", "publicself_probabilistic")
    rise = max(b.p_pear[t_l] - 3 * b.se[t_l], 0.0) - min(b.p_pear[t_r] + 3 * b.se[t_r], 1.0)
    drift = max(abs(p.p_pear[t] - p.p_pear[t_r]) + 3 * (p.se[t] + p.se[t_r]) for t in range(t_r, t_l + 1))
    assert c["values"]["btom_rise"] == pytest.approx(rise, abs=1e-6)
    assert c["values"]["publicself_drift"] == pytest.approx(drift, abs=1e-6)
    assert c["holds"] == bool(c["values"]["btom_rise"] >= 0.05 and drift <= 0.05)


def test_tiny_study(tmp_path):
    from ppl_publicself.paper.observer_study import run_study

    res = run_study(per_type=2, particles=50, out=tmp_path, progress=False)
    assert len(res["rows"]) == 6 and all(r["episodes"] == 2 for r in res["rows"])
    assert (tmp_path / "study.csv").is_file() and (tmp_path / "study.png").is_file()
