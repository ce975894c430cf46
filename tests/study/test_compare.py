"""``publicself compare`` and synthetic participants (ppl_publicself.study).

Posteriors are computed once for the module (exact for deterministic beliefs, SIS with few
particles for probabilistic ones) and shared through one PosteriorCache; every draw is seeded.
"""

import json
import math

import numpy as np
import pandas as pd
import pytest

from ppl_publicself import inference, models
from ppl_publicself.errors import InputError
from ppl_publicself.study import compare as C
from ppl_publicself.study import synthetic as S

PARTICLES = 300  # SIS particles of the fast tests' probabilistic variants
DET = [C.Variant("publicself", "deterministic"), C.Variant("btom", "deterministic"),
       C.Variant("privateself", "deterministic"), C.Variant("privateself", "probabilistic")]


@pytest.fixture(scope="module")
def eps():
    return C.default_episodes()


@pytest.fixture(scope="module")
def cache(eps):
    return C.PosteriorCache(eps, particles=PARTICLES, seed=0)


def _curves(cache, variant, settings=C.Settings()):
    return {n: cache.get(variant, settings, n).p_apple for n in cache.episodes}


def _run(table, cache, **kw):
    kw.setdefault("variants", DET)
    kw.setdefault("bootstrap", 200)
    kw.setdefault("splits", 50)
    kw.setdefault("progress", False)
    return C.compare_into(table, None, episodes=cache.episodes, cache=cache, **kw)


def _csv(tmp_path, text, name="j.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


# ---------------------------------------------------------------------- reading and validation
GOOD = "participant,episode,step,p_apple,rt_ms\np1,simple_pi_a,0,0.5,812\np1,simple_pi_a,1,0.75,640\n"


def test_reads_the_four_columns_in_any_order_and_keeps_others(tmp_path, eps):
    df = C.read_judgments(_csv(tmp_path, GOOD), eps)
    assert list(df["p_apple"]) == [0.5, 0.75] and list(df["step"]) == [0, 1]
    assert set(df["type"]) == {"simple"} and list(df["line"]) == [2, 3] and set(df["source"]) == {""}
    other = "step,p_apple,episode,participant\n3,0.1,blind_pi_p,x\n"
    assert C.read_judgments(_csv(tmp_path, other, "o.csv"), eps)["step"].tolist() == [3]


@pytest.mark.parametrize("text, where, words", [
    ("participant,episode,p_apple\np1,simple_pi_a,0.5\n", "columns", "lack 'step'"),
    ("participant,episode,step,p_apple\np1,no_such_episode,0,0.5\n", "line 2, column 'episode'", "--episodes"),
    ("participant,episode,step,p_apple\np1,simple_pi_a,0,0.5\np1,simple_pi_a,11,0.5\n", "line 3, column 'step'",
     "steps 0 .. 10"),
    ("participant,episode,step,p_apple\np1,simple_pi_a,-1,0.5\n", "line 2, column 'step'", "out of range"),
    ("participant,episode,step,p_apple\np1,simple_pi_a,1.5,0.5\n", "line 2, column 'step'", "whole number"),
    ("participant,episode,step,p_apple\np1,simple_pi_a,0,75\n", "line 2, column 'p_apple'", "divided by 100"),
    ("participant,episode,step,p_apple\np1,simple_pi_a,0,-0.1\n", "line 2, column 'p_apple'", "from 0 to 1"),
    ("participant,episode,step,p_apple\np1,simple_pi_a,0,abc\n", "line 2, column 'p_apple'", "not a number"),
    ("participant,episode,step,p_apple\np1,simple_pi_a,0,nan\n", "line 2, column 'p_apple'", "not a number"),
    ("participant,episode,step,p_apple\n,simple_pi_a,0,0.5\n", "line 2, column 'participant'", "empty participant"),
    ("participant,episode,step,p_apple\np1,simple_pi_a,0,0.5\np2,simple_pi_a,0,0.5\np1,simple_pi_a,0,0.6\n",
     "lines 2, 4", "more than once"),
    ("participant,episode,step,p_apple\n", "judgments", "no rows"),
    ("", "judgments", "empty"),
    ('participant,episode,step,p_apple\np1,simple_pi_a,0,0.5,extra,more\n"unclosed\n', "judgments", "CSV"),
])
def test_bad_judgments_are_refused_with_file_line_column_value_and_fix(tmp_path, eps, text, where, words):
    p = _csv(tmp_path, text)
    with pytest.raises(InputError) as e:
        C.read_judgments(p, eps)
    msg = str(e.value)
    assert str(p) in msg and where in msg and words in msg, msg


def test_missing_file_and_non_utf8(tmp_path, eps):
    with pytest.raises(InputError, match="no such file"):
        C.read_judgments(tmp_path / "none.csv", eps)
    p = tmp_path / "latin.csv"
    p.write_bytes(b"participant,episode,step,p_apple\n\xe9,simple_pi_a,0,0.5\n")
    with pytest.raises(InputError, match="UTF-8"):
        C.read_judgments(p, eps)


def test_extra_episode_file_is_known_by_its_name(tmp_path, eps):
    from ppl_publicself.paper.episodes import episodes_dir

    src = json.loads((episodes_dir() / "blind_pi_p.json").read_text())
    src["name"] = "my_episode"
    f = tmp_path / "ep.json"
    f.write_text(json.dumps(src))
    known = C.load_episodes([f])
    assert "my_episode" in known and C.episode_type(known["my_episode"]) == "blind" and len(known) == 7
    df = C.read_judgments(_csv(tmp_path, "participant,episode,step,p_apple\np,my_episode,7,0.5\n"), known)
    assert df["episode"].tolist() == ["my_episode"]
    src["name"] = "simple_pi_a"
    f.write_text(json.dumps(src))
    with pytest.raises(InputError, match="already known"):
        C.load_episodes([f])
    with pytest.raises(InputError, match="no such episode file"):
        C.load_episodes([tmp_path / "missing.json"])


# ---------------------------------------------------------------------- lining up and r
def test_alignment_is_the_posterior_row_t(cache, eps):
    """Every judgment is set beside row ``step`` of the posterior that inference.infer gives."""
    tab = S.judgments_from_curves({n: np.full(len(e.actions), 0.5) for n, e in eps.items()}, participants=2, seed=1)
    res = _run(tab, cache, exclude=False)
    al = res["aligned"]
    for n in ("simple_pi_a", "misleading_pi_p"):
        post = inference.infer(eps[n], models.make("btom", belief="deterministic"), inference.Enumeration(draws=0))
        d = al[al["episode"] == n]
        np.testing.assert_array_equal(d["btom/deterministic:p_apple"].to_numpy(), post.p_apple[d["step"].to_numpy()])


def test_r_per_type_and_episode_matches_numpy(cache, eps):
    """A tiny set: 3 participants on two episodes, noisy copies of BToM; every r of the summary
    equals numpy's corrcoef on the same points, and n counts them."""
    curves = {n: _curves(cache, C.Variant("btom", "deterministic"))[n] for n in ("misleading_pi_p", "simple_pi_a")}
    tab = S.judgments_from_curves(curves, participants=3, noise=0.2, seed=4)
    res = _run(tab, cache, exclude=False)
    df = C.read_judgments(tab, eps)
    checked = 0
    for row in res["summary"]:
        v = C.Variant(row["model"], row["belief"])
        m = np.ones(len(df), bool) if row["type"] == "all" else (df["type"] == row["type"]).to_numpy().copy()
        if row["episode"] is not None:
            m &= (df["episode"] == row["episode"]).to_numpy()
        x = np.array([cache.get(v, C.Settings(), e).p_apple[t] for e, t in zip(df["episode"][m], df["step"][m])])
        y = df["p_apple"].to_numpy()[m]
        assert row["n"] == m.sum()
        want = np.corrcoef(x, y)[0, 1] if x.std() > 0 else None
        if want is None:
            assert row["r"] is None
        else:
            assert row["r"] == pytest.approx(want, abs=1e-12)
            checked += 1
    assert checked >= 12
    types = {(r["type"], r["episode"]) for r in res["summary"]}
    assert types == {("all", None), ("misleading", None), ("simple", None), ("misleading", "misleading_pi_p"),
                     ("simple", "simple_pi_a")}


def test_pearson_is_nan_for_a_constant_curve():
    assert math.isnan(C.pearson([0.5, 0.5, 0.5], [0.1, 0.2, 0.3]))
    assert C.pearson([0, 1, 2], [1, 3, 5]) == pytest.approx(1.0)


def test_bootstrap_ci_contains_r_is_seeded_and_resamples_participants(cache):
    rng = np.random.default_rng(0)
    pid = np.repeat(np.arange(15), 20)
    x = rng.uniform(size=len(pid))
    y = x + rng.normal(0, 0.3, size=len(pid)) + rng.normal(0, 0.3, size=15)[pid]  # a per-participant offset
    r = C.pearson(x, y)
    a = C.bootstrap_r(x, y, pid, C.bootstrap_counts(15, 500, seed=3))
    b = C.bootstrap_r(x, y, pid, C.bootstrap_counts(15, 500, seed=3))
    c = C.bootstrap_r(x, y, pid, C.bootstrap_counts(15, 500, seed=4))
    assert a[0] < r < a[1]
    assert a == b and a != c  # the same bits twice; another seed differs
    # resampling participants (not points): each resample draws 15 participants, all 20 of each one's points
    counts = C.bootstrap_counts(15, 500, seed=3)
    assert (counts.sum(1) == 15).all()
    # the interval from the sums equals a direct resampling of the participants' rows
    k = counts[0]
    idx = np.concatenate([np.flatnonzero(pid == i) for i in range(15) for _ in range(k[i])])
    direct = C.pearson(x[idx], y[idx])
    via = C._r_of_sums(k @ C._participant_sums(x, y, pid, 15))
    assert via == pytest.approx(direct, abs=1e-12)


def test_compare_results_are_reproducible_bit_for_bit(cache):
    tab = S.judgments_from_curves(_curves(cache, C.Variant("btom", "deterministic")), participants=6, seed=2)
    a, b = _run(tab, cache), _run(tab, cache)
    assert json.dumps(a["summary"]) == json.dumps(b["summary"])
    assert a["reliability"] == b["reliability"]
    for row in a["summary"]:
        if row["r"] is not None:
            assert row["ci_low"] <= row["r"] <= row["ci_high"]


# ---------------------------------------------------------------------- exclusion rule
def _exclusion_table(cache):
    """Participant 'spawn' answers 0.9 everywhere (reading the spawn point, as the paper's two
    excluded participants did); 'ideal' answers 0.5 before any action, then BToM's curve;
    'simple-only' answered only episodes without pre-action steps."""
    btom = _curves(cache, C.Variant("btom", "deterministic"))
    rows = []
    for n in ("misleading_pi_a", "misleading_pi_p", "simple_pi_a"):
        k = C.pre_action_steps(cache, n)
        for t, p in enumerate(btom[n]):
            rows.append(("spawn", n, t, 0.9))
            rows.append(("ideal", n, t, 0.5 if t < k else float(p)))
    rows += [("simple-only", "simple_pi_a", t, float(p)) for t, p in enumerate(btom["simple_pi_a"])]
    return pd.DataFrame(rows, columns=["participant", "episode", "step", "p_apple"])


def test_pre_action_steps_of_the_shipped_episodes(cache):
    pre = {n: C.pre_action_steps(cache, n) for n in cache.episodes}
    assert pre == {"simple_pi_a": 0, "simple_pi_p": 0, "blind_pi_a": 0, "blind_pi_p": 0,
                   "misleading_pi_a": 6, "misleading_pi_p": 4}
    # the observer's models are at even odds there: nothing has been seen
    for n in ("misleading_pi_a", "misleading_pi_p"):
        for v in ("publicself", "btom"):
            p = cache.get(C.Variant(v, "deterministic"), C.Settings(), n).p_apple[: pre[n]]
            np.testing.assert_allclose(p, 0.5, atol=1e-12)


def test_exclusion_rule_excludes_a_spawn_reader_and_keeps_an_ideal_observer(cache):
    res = _run(_exclusion_table(cache), cache)
    ex = res["exclusions"].set_index("participant")
    assert res["excluded"] == ["spawn"]
    assert ex.loc["spawn", "mean_abs_dev"] == pytest.approx(0.4)
    assert ex.loc["spawn", "pre_action_answers"] == 10 and "excluded" in ex.loc["spawn", "reason"]
    assert ex.loc["ideal", "mean_abs_dev"] == 0.0 and not ex.loc["ideal", "excluded"]
    assert not ex.loc["simple-only", "excluded"] and "cannot judge" in ex.loc["simple-only", "reason"]
    assert set(res["aligned"]["participant"]) == {"ideal", "simple-only"}
    # switched off: everyone is kept, and the table says what the rule would have done
    off = _run(_exclusion_table(cache), cache, exclude=False)
    assert off["excluded"] == [] and set(off["aligned"]["participant"]) == {"spawn", "ideal", "simple-only"}
    offex = off["exclusions"].set_index("participant")
    assert "would have been excluded" in offex.loc["spawn", "reason"] and offex.loc["spawn", "rule_excludes"]
    assert not offex["excluded"].any()
    # a higher threshold keeps the spawn reader
    assert _run(_exclusion_table(cache), cache, exclude_threshold=0.45)["excluded"] == []


def test_everyone_excluded_is_a_clear_error(cache):
    tab = S.judgments_from_curves(_curves(cache, C.Variant("privateself", "deterministic")), participants=3, seed=0)
    with pytest.raises(InputError, match="every participant .3. was excluded.*--no-exclude"):
        _run(tab, cache)


# ---------------------------------------------------------------------- reliability
def test_split_half_reliability_is_one_for_noiseless_and_near_zero_for_random(cache):
    curves = _curves(cache, C.Variant("btom", "deterministic"))
    same = _run(S.judgments_from_curves(curves, participants=8, noise=0.0, seed=0), cache)
    assert same["reliability"]["all"]["reliability"] == pytest.approx(1.0, abs=1e-12)
    noisy = _run(S.judgments_from_curves(curves, participants=8, noise=0.15, seed=0), cache)
    assert 0.9 < noisy["reliability"]["all"]["reliability"] < 1.0
    rnd = _run(S.judgments_from_curves(curves, participants=8, responder="random", seed=0), cache, exclude=False)
    assert abs(rnd["reliability"]["all"]["reliability"]) < 0.3
    assert C.split_half(np.ones((1, 5)))["splits"] == 0  # one participant: no halves


# ---------------------------------------------------------------------- ranking
def test_variant_curves_differ_on_the_shipped_episodes_except_the_identity(cache):
    """Every pair of the six variants differs by > 0.1 somewhere on the shipped episodes, except
    deterministic PublicSelf and BToM, which coincide by construction (equal cones)."""
    curves = {v: np.concatenate([cache.get(v, C.Settings(), n).p_apple for n in cache.episodes]) for v in C.VARIANTS}
    for i, a in enumerate(C.VARIANTS):
        for b in C.VARIANTS[i + 1:]:
            d = float(np.abs(curves[a] - curves[b]).max())
            if {a.key, b.key} == {"publicself/deterministic", "btom/deterministic"}:
                assert d < 1e-9
            else:
                assert d > 0.1, (a, b, d)


@pytest.mark.parametrize("source", ["privateself/deterministic", "privateself/probabilistic", "btom/deterministic"])
def test_synthetic_participants_rank_their_variant_first(cache, source):
    v = C.parse_variant(source)
    tab = S.judgments_from_curves(_curves(cache, v), participants=12, noise=0.1, seed=11)
    res = _run(tab, cache, variants=C.VARIANTS, exclude=False)  # PrivateSelf answers before seeing: the rule drops it
    first = [r for r in res["ranking"] if r["rank"] == 1]
    assert v.key in {f"{r['model']}/{r['belief']}" for r in first}
    if v.model == "btom":  # tied with its identical twin, deterministic PublicSelf, and nothing else
        assert {f"{r['model']}/{r['belief']}" for r in first} == {"btom/deterministic", "publicself/deterministic"}
        assert first[0]["identical_to"] == ["PublicSelf (deterministic)"] or first[1]["identical_to"]
    else:
        assert len(first) == 1
    second = [r for r in res["ranking"] if r["rank"] > 1][0]
    assert first[0]["ci_low"] > second["ci_high"]  # first by more than its interval


def test_fit_recovers_the_rationality_of_the_synthetic_participants(cache):
    """Drawn from deterministic BToM at rationality 2 (20 participants, N(0, 0.1^2) noise): every
    leave-one-episode-out fold picks 2 from the grid (error 0), and the held-out r beats the
    unfitted r (rationality 1)."""
    v = C.Variant("btom", "deterministic")
    tab = S.judgments_from_curves(_curves(cache, v, C.Settings(rationality=2.0)), participants=20, seed=5)
    res = _run(tab, cache, variants=[v, C.Variant("privateself", "deterministic")], fit=True,
               grid={"rationality": [0.5, 1.0, 2.0, 4.0]})
    folds = res["fit"]["variants"]["btom/deterministic"]["folds"]
    assert len(folds) == 6 and [f["settings"]["rationality"] for f in folds] == [2.0] * 6
    held = res["fit"]["variants"]["btom/deterministic"]["held_out"]
    default = [r for r in res["summary"] if r["settings"] == "default" and r["type"] == "all" and r["model"] == "btom"][0]
    assert held["r"] > default["r"] and held["settings"] == "held-out fit"
    assert res["ranking_fitted"][0]["model"] == "btom"


def test_fit_recovers_an_off_grid_rationality_to_the_nearest_grid_points(cache):
    """Rationality 1.5 (between grid points 1 and 2) in logit-space noise: every fold picks 1 or 2."""
    v = C.Variant("privateself", "deterministic")
    tab = S.judgments_from_curves(_curves(cache, v, C.Settings(rationality=1.5)), participants=20, noise=0.8,
                                  noise_space="logit", seed=6)
    res = _run(tab, cache, variants=[v], fit=True, exclude=False, grid={"rationality": [0.5, 1.0, 2.0, 4.0]})
    chosen = [f["settings"]["rationality"] for f in res["fit"]["variants"][v.key]["folds"]]
    assert set(chosen) <= {1.0, 2.0}, chosen


def test_grid_parsing():
    assert C.parse_grid(None) == C.DEFAULT_GRID
    assert C.parse_grid(["rationality=1,2", "p_detect=0.6"]) == {"rationality": (1.0, 2.0), "p_detect": (0.6,)}
    for bad, words in ((["beta=1"], "unknown setting"), (["rationality"], "NAME=V1"), (["rationality=a"], "numbers"),
                       (["p_detect=1.5"], "from 0 to 1"), (["prior_apple=0"], "inside")):
        with pytest.raises(InputError, match=words):
            C.parse_grid(bad)
    pts = C.grid_points({"rationality": (1, 2), "p_detect": (0.5, 0.8)}, C.Settings(), "deterministic")
    assert [p.rationality for p in pts] == [1, 2]  # p_detect does not enter deterministic beliefs


# ---------------------------------------------------------------------- outputs and labels
def test_summary_json_schema_and_synthetic_labels(cache, tmp_path):
    tab = S.judgments_from_curves(_curves(cache, C.Variant("btom", "deterministic")), participants=5, seed=9)
    csv = tmp_path / "synthetic.csv"
    S.write_judgments(tab, csv)
    assert set(pd.read_csv(csv)["source"]) == {"synthetic"}
    out = tmp_path / "comparison"
    res = C.compare(csv, out, episodes=cache.episodes, cache=cache, variants=DET[:3], bootstrap=100, splits=20,
                    fit=True, grid={"rationality": [1.0, 2.0]}, progress=False)
    rows = json.loads((out / "summary.json").read_text())
    assert isinstance(rows, list) and rows == json.loads(json.dumps(res["summary"]))
    keys = {"model", "belief", "type", "episode", "r", "ci_low", "ci_high", "n"}
    for r in rows:
        assert keys <= set(r) and r["data"] == "synthetic" and r["settings"] in ("default", "held-out fit")
        assert r["model"] in ("publicself", "btom", "privateself") and r["belief"] in ("deterministic", "probabilistic")
        assert isinstance(r["n"], int) and r["n"] > 0
        assert all(r[k] is None or isinstance(r[k], float) for k in ("r", "ci_low", "ci_high"))
        assert (r["episode"] is None) == (r["type"] in ("all", "simple", "misleading", "blind") and r["episode"] is None)
    per_type = [r for r in rows if r["episode"] is None and r["type"] != "all"]
    assert {r["type"] for r in per_type} == {"simple", "misleading", "blind"}
    assert {r["episode"] for r in rows if r["episode"]} == set(cache.episodes)
    assert len([r for r in rows if r["type"] == "all"]) == 6  # 3 variants x (default, held-out)
    report = (out / "report.md").read_text()
    assert report.startswith("# Model comparison on SYNTHETIC participants (not human data)")
    assert "human data" not in report.replace("not human data", "")
    assert "<title>Model comparison (SYNTHETIC participants)</title>" in (out / "report.html").read_text()
    for f in ("ranking.csv", "aligned.csv", "exclusions.csv", "participants.csv", "reliability.json", "fit.json",
              "figures/scatter.png",
              "figures/ranking.png", "figures/steps_misleading_pi_p.png"):
        assert (out / f).is_file(), f
    assert json.loads((out / "reliability.json").read_text())["data"] == "synthetic"
    # a folder holding something else is refused before any work
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="notes.txt"):
        C.compare(csv, tmp_path / "busy", episodes=cache.episodes, cache=cache, progress=False)


def test_data_labels(cache, eps):
    base = S.judgments_from_curves(_curves(cache, C.Variant("btom", "deterministic")), participants=2, seed=0)
    assert C.data_label(C.read_judgments(base, eps))["data"] == "synthetic"
    plain = base.drop(columns=["source"])
    lab = C.data_label(C.read_judgments(plain, eps))
    assert lab["data"] == "unlabelled" and "unstated origin" in lab["text"]
    exp = base.assign(source="experiment")
    assert C.data_label(C.read_judgments(exp, eps))["data"] == "experiment"
    mixed = base.assign(source=np.where(base["participant"] == "synthetic-0", "synthetic", "experiment"))
    lab = C.data_label(C.read_judgments(mixed, eps))
    assert lab["data"] == "mixed" and "1 of 2 participants are synthetic" in lab["text"]


def test_synthetic_generator_checks_and_noise():
    curves = {"e": [0.0, 0.5, 1.0]}
    t = S.judgments_from_curves(curves, participants=3, noise=0.0, seed=0)
    assert t["p_apple"].tolist() == [0.0, 0.5, 1.0] * 3 and set(t["source"]) == {"synthetic"}
    a = S.judgments_from_curves(curves, participants=3, noise=0.3, seed=1)
    b = S.judgments_from_curves(curves, participants=3, noise=0.3, seed=1)
    assert a.equals(b) and a["p_apple"].between(0, 1).all()
    lg = S.judgments_from_curves(curves, participants=50, noise=1.0, noise_space="logit", seed=1)
    assert lg["p_apple"].between(0, 1).all() and (lg["p_apple"] > 0).all()
    for kw, words in (({"participants": 0}, "participants"), ({"noise": -1}, "noise"),
                      ({"noise_space": "odds"}, "noise_space"), ({"responder": "lazy"}, "responder")):
        with pytest.raises(InputError, match=words):
            S.judgments_from_curves(curves, **kw)
    with pytest.raises(InputError, match="probabilities"):
        S.judgments_from_curves({"e": [0.5, 1.5]})


# ---------------------------------------------------------------------- command line
def test_cli_synthetic_judgments_then_compare(tmp_path, capsys):
    from ppl_publicself.cli import main

    csv = tmp_path / "syn.csv"
    assert main(["synthetic-judgments", "--model", "privateself", "--belief", "deterministic", "--participants", "6",
                 "--seed", "2", "--out", str(csv)]) == 0
    assert "6 SYNTHETIC participants" in capsys.readouterr().out
    out = tmp_path / "cmp"
    assert main(["compare", str(csv), "--out", str(out), "--no-exclude", "--models", "privateself/deterministic",
                 "btom/deterministic", "--bootstrap", "50", "--splits", "10", "--grid", "rationality=0.5,1,2"]) == 0
    said = capsys.readouterr().out
    assert "SYNTHETIC participants" in said and "1. PrivateSelf (deterministic)" in said
    assert "held-out (leave-one-episode-out) fit" in said and "per fold: [1.0]" in said
    assert (out / "summary.json").is_file() and (out / "report.html").is_file()
    # with the rule on, every PrivateSelf participant is excluded: a clear error, exit 2, nothing written
    assert main(["compare", str(csv), "--out", str(tmp_path / "cmp2"), "--models", "btom"]) == 2
    assert "--no-exclude" in capsys.readouterr().err and not (tmp_path / "cmp2").exists()
    bad = _csv(tmp_path, "participant,episode,step,p_apple\np,simple_pi_a,0,50\n", "bad.csv")
    assert main(["compare", str(bad), "--out", str(tmp_path / "c3")]) == 2
    err = capsys.readouterr().err
    assert "bad.csv" in err and "line 2, column 'p_apple'" in err and "divided by 100" in err
    assert main(["compare", str(csv), "--out", str(tmp_path / "c4"), "--models", "nobody/deterministic"]) == 2
    assert main(["compare", str(csv), "--out", str(tmp_path / "c5"), "--grid", "beta=1"]) == 2


# ---------------------------------------------------------------------- the full default run
@pytest.mark.slow
def test_full_default_compare_ranks_probabilistic_publicself_first(tmp_path):
    """The command's defaults (all six variants, SIS with 2000 particles): synthetic participants
    drawn from probabilistic PublicSelf at rationality 2 (curves from SIS seed 1; the comparison
    uses seed 0 and rationality 1) rank it first, alone.

    Not asserted, because it does not hold: the held-out fit of probabilistic PublicSelf does not
    recover rationality 2 here. On misleading_pi_p, SIS with 2000 particles is not reproducible
    across seeds (seeds 0 and 1 differ by up to 0.5 to 0.6 in P(apple) at rationality 2, within
    their combined s.e. of 0.44 to 0.54, with 8 to 16 steps unresolved; once up to 1.0 under a
    genealogy s.e. of 0.03 and 0.18), so the curve the participants were drawn from is not the
    one the comparison computes; the deterministic variants, computed exactly, recover it (the
    fast tests)."""
    eps = C.default_episodes()
    gen = C.PosteriorCache(eps, particles=2000, seed=1)
    v = C.Variant("publicself", "probabilistic")
    curves = {n: gen.get(v, C.Settings(rationality=2.0), n).p_apple for n in eps}
    csv = tmp_path / "syn.csv"
    S.write_judgments(S.judgments_from_curves(curves, participants=20, seed=3), csv)
    res = C.compare(csv, tmp_path / "cmp", progress=False)
    first = [r for r in res["ranking"] if r["rank"] == 1]
    assert [(r["model"], r["belief"]) for r in first] == [("publicself", "probabilistic")]


def test_per_participant_r_tells_a_model_answerer_from_a_random_one(cache):
    """As the browser test's two scripted participants: one answers a model curve plus seeded noise
    (r >= 0.95 against that model), one answers at random (|r| < 0.2)."""
    curves = _curves(cache, C.Variant("btom", "deterministic"))
    good = S.judgments_from_curves(curves, participants=1, noise=0.05, seed=1, prefix="model")
    rnd = S.judgments_from_curves(curves, participants=1, responder="random", seed=2, prefix="random")
    res = _run(pd.concat([good, rnd]), cache, exclude=False)
    pp = res["per_participant"].set_index(["participant", "model", "belief"])["r"]
    assert pp[("model-0", "btom", "deterministic")] >= 0.95
    assert abs(pp[("random-0", "btom", "deterministic")]) < 0.2


def test_probabilistic_posteriors_are_checked_against_a_second_seed(eps):
    """The seed check reruns SIS with seed + 1: the same bits as a cache seeded so, and a
    difference measured in units of the two runs' reported s.e.; deterministic variants, exact,
    are not checked."""
    a = C.PosteriorCache(eps, particles=PARTICLES, seed=0)
    b = C.PosteriorCache(eps, particles=PARTICLES, seed=1)
    v = C.Variant("btom", "probabilistic")
    chk = a.seed_check(v, C.Settings(), "simple_pi_a")
    d = np.abs(a.get(v, C.Settings(), "simple_pi_a").p_apple - b.get(v, C.Settings(), "simple_pi_a").p_apple)
    assert chk["max_diff"] == pytest.approx(float(d.max()), abs=0) and chk["step"] == int(np.argmax(d))
    assert chk["z"] >= 0 and np.isfinite(chk["max_diff"])
    pa, pb = a.get(v, C.Settings(), "simple_pi_a"), b.get(v, C.Settings(), "simple_pi_a")
    width = 3 * np.sqrt(pa.mc_se ** 2 + pb.mc_se ** 2) + 0.01  # the package's one rule for seeds apart
    assert chk["disagree_steps"] == np.flatnonzero(np.abs(pa.p_apple - pb.p_apple) > width).tolist()
    assert a.seed == 0  # the cache's own seed is left as it was
    assert a.seed_check(C.Variant("btom", "deterministic"), C.Settings(), "simple_pi_a") is None


def test_too_few_participants_give_no_point_intervals_and_a_note(cache, tmp_path, capsys):
    """One participant: every bootstrap resample is that participant, so an interval would be the
    point r. None is given (null in every JSON, strictly parsed), the run says why, and with
    MIN_PARTICIPANTS_CI participants the intervals are back."""
    from ppl_publicself.study.compare.tables import MIN_PARTICIPANTS_CI

    curves = _curves(cache, C.Variant("btom", "deterministic"))
    one = S.judgments_from_curves(curves, participants=1, noise=0.1, seed=3)
    out = tmp_path / "one"
    res = C.compare_into(one, out, episodes=cache.episodes, cache=cache, variants=DET, bootstrap=200, splits=20,
                         progress=False, exclude=False, figures=False)
    assert all(r["ci_low"] is None and r["ci_high"] is None for r in res["summary"])
    assert any(r["r"] is not None for r in res["summary"])
    assert any("1 participant(s)" in n and "no bootstrap intervals" in n for n in res["notes"])

    def strict(name):
        raise ValueError(f"non-strict JSON constant {name}")

    for f in out.glob("*.json"):
        json.loads(f.read_text(), parse_constant=strict)
    enough = S.judgments_from_curves(curves, participants=MIN_PARTICIPANTS_CI, noise=0.1, seed=3)
    res = _run(enough, cache, exclude=False)
    assert all(r["ci_low"] is not None for r in res["summary"] if r["r"] is not None)
    assert not any("no bootstrap intervals" in n for n in res["notes"])


def test_every_exclusion_rule_is_applied_and_reported_per_rule(cache, tmp_path, capsys):
    """Speeding (median reaction time), a failed comprehension check and failed attention checks
    (from the sessions export) each exclude, and the table and counts say which rule did."""
    from ppl_publicself.cli import main

    curves = _curves(cache, C.Variant("btom", "deterministic"))
    tab = S.judgments_from_curves(curves, participants=8, noise=0.1, seed=9)
    pids = sorted(set(tab["participant"]))
    tab["rt_ms"] = 1500.0
    tab.loc[tab["participant"] == pids[0], "rt_ms"] = 120.0  # too fast to have looked
    sessions = tmp_path / "sessions.csv"
    sessions.write_text("participant,event,field,value,received_at\n"
                        f"{pids[1]},comprehension,passed,false,t\n{pids[1]},comprehension,failures,3,t\n"
                        f"{pids[2]},catch,passed,1,t\n{pids[2]},catch,of,2,t\n"
                        f"{pids[3]},comprehension,passed,true,t\n{pids[3]},catch,passed,2,t\n{pids[3]},catch,of,2,t\n")
    res = _run(tab, cache, sessions=str(sessions))
    ex = res["exclusions"].set_index("participant")
    assert ex.loc[pids[0], "rules"] == "speeding" and "median reaction time 120 ms" in ex.loc[pids[0], "reason"]
    assert ex.loc[pids[1], "rules"] == "comprehension" and ex.loc[pids[2], "rules"] == "catch"
    assert ex.loc[pids[3], "rules"] == "" and not ex.loc[pids[3], "excluded"]
    assert ex.loc[pids[3], "comprehension"].startswith("passed") and ex.loc[pids[3], "catch"] == "2 of 2"
    assert res["excluded_by_rule"]["speeding"] == 1 and res["excluded_by_rule"]["comprehension"] == 1
    assert res["excluded_by_rule"]["catch"] == 1
    assert set(res["excluded"]) >= {pids[0], pids[1], pids[2]}
    assert not set(res["aligned"]["participant"]) & {pids[0], pids[1], pids[2]}
    off = _run(tab, cache, sessions=str(sessions), min_rt_ms=0.0)
    assert "speeding" not in ";".join(off["exclusions"]["rules"])
    csv_path = tmp_path / "j.csv"
    tab.to_csv(csv_path, index=False)
    assert main(["compare", str(csv_path), "--models", "btom/deterministic", "--bootstrap", "20", "--sessions",
                 str(tmp_path / "missing.csv"), "--out", str(tmp_path / "c")]) == 2
    assert "--sessions" in capsys.readouterr().err


def test_judged_steps_whose_model_answer_is_unresolved_get_a_note(cache):
    """Where a probabilistic variant's posterior is unresolved at a judged step (the sampler could
    not bring its error under the target), the comparison says so, naming the variant, the episode
    and the steps; exact (deterministic) variants never are."""
    v, det = C.Variant("publicself", "probabilistic"), C.Variant("btom", "deterministic")
    post = cache.get(v, C.Settings(), "blind_pi_p")
    bad = np.flatnonzero(post.unresolved_steps).tolist()
    assert bad, "unresolved steps at these particles (else the note is not tested)"
    curves = {"blind_pi_p": cache.get(det, C.Settings(), "blind_pi_p").p_apple}
    table = S.judgments_from_curves(curves, participants=4, noise=0.1, seed=5)
    res = _run(table, cache, variants=[v, det], exclude=False)
    notes = [n for n in res["notes"] if "unresolved at" in n]
    judged = sorted(set(table["step"]))
    shown = [t for t in judged if t in bad]
    assert notes == [f"{v.label} on blind_pi_p: the model's answer is unresolved at {len(shown)} of {len(judged)} "
                     f"judged steps (t = {', '.join(map(str, shown))}): its Monte Carlo error stays above the "
                     "sampler's target there (or follows such a step), so it is not decided; rerun with more "
                     "--particles before reading this variant on those steps"]
