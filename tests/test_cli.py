import json
import subprocess
import sys

import pytest

from ppl_publicself.cli import main
from ppl_publicself.world import Episode


def test_simulate_seed_then_replay_counterfactual_then_render(tmp_path, minimal_scenario_dict, capsys):
    ep_path = tmp_path / "ep.json"
    assert main(["simulate", "--seed", "4", "--policy", "random", "--out", str(ep_path)]) == 0
    ep = Episode.load(ep_path)
    assert ep.seed == 4 and ep.policy == "random"
    # the same command twice gives the same bytes
    ep2_path = tmp_path / "ep2.json"
    main(["simulate", "--seed", "4", "--policy", "random", "--out", str(ep2_path)])
    assert ep_path.read_bytes() == ep2_path.read_bytes()

    # counterfactual: the recorded actions in an edited scenario
    sc = ep.scenario.to_dict()
    sc_path = tmp_path / "edited.json"
    sc_path.write_text(json.dumps(sc))
    cf_path = tmp_path / "cf.json"
    assert main(["simulate", "--scenario", str(sc_path), "--actions", str(ep_path), "--out", str(cf_path)]) == 0
    cf = Episode.load(cf_path)
    assert cf.actions == ep.actions and (cf.poses == ep.poses).all()  # unedited: identical

    gif = tmp_path / "ep.gif"
    assert main(["render", str(ep_path), "--out", str(gif)]) == 0
    from PIL import Image

    with Image.open(gif) as im:
        assert im.n_frames == len(ep) + 1
        assert im.size[0] > 1000


def test_simulate_from_scenario_file(tmp_path, minimal_scenario_dict):
    sc_path = tmp_path / "s.json"
    sc_path.write_text(json.dumps(minimal_scenario_dict))
    out = tmp_path / "e.json"
    assert main(["simulate", "--scenario", str(sc_path), "--seed", "1", "--max-steps", "30", "--out", str(out)]) == 0
    assert len(Episode.load(out)) <= 30


@pytest.mark.parametrize("edit, words", [
    (lambda d: d["fruits"].pop(), ["fruits", "exactly 4"]),
    (lambda d: d["fruits"][0].update(kind="banana"), ["fruits[0].kind", "banana"]),
    (lambda d: d["actor"].update(heading_deg="up"), ["actor.heading_deg", "'up'"]),
])
def test_cli_bad_scenario_clear_error_no_file(tmp_path, minimal_scenario_dict, capsys, edit, words):
    edit(minimal_scenario_dict)
    sc_path = tmp_path / "s.json"
    sc_path.write_text(json.dumps(minimal_scenario_dict))
    out = tmp_path / "e.json"
    assert main(["simulate", "--scenario", str(sc_path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "error" in err
    for w in words:
        assert w in err
    assert not out.exists()


def test_cli_unknown_policy_and_bad_render_target(tmp_path, capsys):
    assert main(["simulate", "--seed", "1", "--policy", "clever", "--out", str(tmp_path / "x.json")]) == 2
    assert "policy = 'clever'" in capsys.readouterr().err
    main(["simulate", "--seed", "1", "--out", str(tmp_path / "x.json")])
    assert main(["render", str(tmp_path / "x.json"), "--out", str(tmp_path / "x.mp4")]) == 2
    assert "--out" in capsys.readouterr().err and not (tmp_path / "x.mp4").exists()


def test_console_script_runs():
    r = subprocess.run([sys.executable, "-m", "ppl_publicself.cli", "--version"], capture_output=True, text=True)
    assert r.returncode == 0 and "ppl-publicself" in r.stdout


def test_infer_and_plot_cli(tmp_path):
    import pandas as pd

    from ppl_publicself.cli import main
    from ppl_publicself.paper.episodes import episodes_dir

    ep = str(episodes_dir() / "misleading_pi_a.json")
    out = tmp_path / "post.csv"
    assert main(["infer", ep, "--model", "btom", "--belief", "probabilistic", "--engine", "sis",
                 "--particles", "200", "--seed", "3", "--out", str(out)]) == 0
    df = pd.read_csv(out)
    assert list(df.columns[:7]) == ["t", "p_apple", "p_pear", "se", "ess", "states", "log_evidence"]
    assert ((df.p_apple + df.p_pear - 1).abs() < 1e-6).all()
    assert main(["infer", ep, "--model", "publicself", "--out", str(tmp_path / "det.csv")]) == 0
    assert main(["plot", str(out), str(tmp_path / "det.csv"), "--out", str(tmp_path / "p.png")]) == 0
    assert (tmp_path / "p.png").stat().st_size > 1000
    assert main(["infer", ep, "--engine", "sis", "--particles", "0", "--out", str(tmp_path / "x.csv")]) == 2
    assert not (tmp_path / "x.csv").exists()


def test_infer_candidate_factor_is_the_engines(tmp_path):
    """``--candidate-factor`` reaches ``SIS(candidate_factor=...)``: the CSV's P(apple) is the API's."""
    import pandas as pd

    from ppl_publicself import Episode, inference, models
    from ppl_publicself.cli import main
    from ppl_publicself.paper.episodes import episodes_dir

    ep = str(episodes_dir() / "misleading_pi_a.json")
    out = tmp_path / "post.csv"
    assert main(["infer", ep, "--model", "btom", "--belief", "probabilistic", "--particles", "64",
                 "--max-particles", "256", "--exact-states", "0", "--exact-growth", "3", "--candidate-factor", "4",
                 "--flag-after", "1", "--seed", "2", "--out", str(out)]) == 0
    post = inference.infer(Episode.load(ep), models.make("btom", belief="probabilistic"),
                           inference.SIS(exact_states=0, particles=64, max_particles=256, exact_growth=3,
                                         candidate_factor=4, flag_after=1, seed=2))
    got = pd.read_csv(out)
    assert got.p_apple.tolist() == pytest.approx(post.p_apple.tolist(), abs=1e-9)
    assert got.unresolved.tolist() == post.unresolved_steps.astype(int).tolist()
    assert main(["infer", ep, "--belief", "probabilistic", "--flag-after", "-1", "--out", str(tmp_path / "x.csv")]) == 2
    assert main(["infer", ep, "--belief", "probabilistic", "--candidate-factor", "0", "--out", str(tmp_path / "x.csv")]) == 2
    assert main(["infer", ep, "--belief", "probabilistic", "--exact-growth", "-1", "--out", str(tmp_path / "x.csv")]) == 2
    assert not (tmp_path / "x.csv").exists()


def test_infer_chains_writes_the_pooled_posterior_and_names_where_the_runs_disagree(tmp_path, capsys):
    """``--chains N`` is ``inference.pool(inference.infer_chains(...))``: the CSV is the API's pooled
    posterior, the stderr line names the steps where the runs disagree, and exact enumeration,
    which gives one answer every run, refuses more than one chain."""
    import pandas as pd

    from ppl_publicself import Episode, inference, models
    from ppl_publicself.cli import main
    from ppl_publicself.paper.episodes import episodes_dir

    ep = str(episodes_dir() / "misleading_pi_p.json")
    out = tmp_path / "post.csv"
    args = ["infer", ep, "--model", "btom", "--belief", "probabilistic", "--rationality", "2", "--particles", "100",
            "--max-particles", "100", "--seed", "0", "--chains", "3", "--out", str(out)]
    assert main(args) == 0
    captured = capsys.readouterr()
    posts = inference.infer_chains(Episode.load(ep), models.make("btom", belief="probabilistic", rationality=2.0),
                                   inference.SIS(particles=100, max_particles=100, seed=0), chains=3)
    pooled = inference.pool(posts)
    csv = pd.read_csv(out)
    assert csv.p_apple.tolist() == pytest.approx(pooled.p_apple.tolist(), abs=1e-9)
    assert csv.se.tolist() == pytest.approx(pooled.mc_se.tolist(), abs=1e-9)
    assert csv.unresolved.tolist() == pooled.unresolved_steps.astype(int).tolist()
    assert csv.particles.tolist() == (3 * posts[0].particles).tolist()
    apart = pooled.meta["pooled"]["disagree_steps"]
    assert apart, "these runs disagree somewhere (else the line below is not tested)"
    assert "pooled over 3 runs" in captured.out
    assert "the 3 runs disagree there beyond their errors" in captured.err
    record = json.loads((tmp_path / "post.csv.json").read_text())  # how the CSV was made
    assert record["csv"] == "post.csv" and record["arguments"]["chains"] == 3
    import hashlib
    from pathlib import Path
    assert record["episode_file"]["sha256"] == hashlib.sha256(Path(ep).read_bytes()).hexdigest()
    assert record["model_and_engine"]["pooled_seeds"] == [0, 1, 2]
    assert record["model_and_engine"]["pooled_disagree_steps"] == apart
    assert json.loads(record["model_and_engine"]["engine_settings"])["particles"] == 100
    first, first_record = out.read_bytes(), (tmp_path / "post.csv.json").read_bytes()
    assert main(args) == 0 and out.read_bytes() == first  # the same bytes again
    assert (tmp_path / "post.csv.json").read_bytes() == first_record
    from ppl_publicself.cli.inference import _made_by
    assert _made_by(out) == " (btom, probabilistic, sis, pooled over 3 runs)"  # plot's label, from the record
    assert main(["plot", str(out), "--out", str(tmp_path / "p.png")]) == 0  # with its unresolved steps marked
    (tmp_path / "post.csv.json").write_text("{not json")  # the record is optional: a broken one is not used
    assert _made_by(out) == "" and main(["plot", str(out), "--out", str(tmp_path / "p.png")]) == 0
    assert main(["infer", ep, "--model", "btom", "--chains", "2", "--out", str(tmp_path / "x.csv")]) == 2
    assert "--chains" in capsys.readouterr().err
    assert main(["infer", ep, "--belief", "probabilistic", "--chains", "0", "--out", str(tmp_path / "x.csv")]) == 2
    assert not (tmp_path / "x.csv").exists() and not (tmp_path / "x.csv.json").exists()


def test_infer_chains_on_local_workers_write_the_same_bytes(tmp_path, capsys):
    """``--chains 3 --workers 2`` spreads the runs over a local cluster: the CSV and its record are
    the bytes of the runs made here; ``--workers`` without chains to spread is refused."""
    from ppl_publicself.cli import main
    from ppl_publicself.paper.episodes import episodes_dir

    ep = str(episodes_dir() / "blind_pi_p.json")
    base = ["infer", ep, "--model", "publicself", "--belief", "probabilistic", "--particles", "100",
            "--max-particles", "200", "--chains", "3"]
    assert main(base + ["--out", str(tmp_path / "here.csv")]) == 0
    assert main(base + ["--workers", "2", "--out", str(tmp_path / "there.csv")]) == 0
    assert (tmp_path / "here.csv").read_bytes() == (tmp_path / "there.csv").read_bytes()
    here = json.loads((tmp_path / "here.csv.json").read_text())
    there = json.loads((tmp_path / "there.csv.json").read_text())
    assert {k: v for k, v in here.items() if k not in ("csv", "arguments")} == \
        {k: v for k, v in there.items() if k not in ("csv", "arguments")}
    capsys.readouterr()
    assert main(["infer", ep, "--belief", "probabilistic", "--workers", "2", "--out", str(tmp_path / "x.csv")]) == 2
    assert "--chains 2 or more" in capsys.readouterr().err and not (tmp_path / "x.csv").exists()


def test_infer_defaults_are_the_engines(tmp_path):
    """``publicself infer`` with probabilistic beliefs and no engine flags runs ``inference.SIS()`` at
    its defaults (from 2,000 particles, one exact population up to 20,000 states): the CSV's P(apple)
    and errors are the API's."""
    import pandas as pd

    from ppl_publicself import Episode, inference, models
    from ppl_publicself.cli import main
    from ppl_publicself.paper.episodes import episodes_dir

    eng = inference.SIS().checked()
    assert (eng.particles, eng.exact_states, eng.max_particles, eng.target_error) == (2000, 20000, 16000, 0.02)
    ep = str(episodes_dir() / "simple_pi_p.json")  # outgrows the exact bounds within a step: replicates
    out = tmp_path / "post.csv"
    assert main(["infer", ep, "--model", "btom", "--belief", "probabilistic", "--out", str(out)]) == 0
    post = inference.infer(Episode.load(ep), models.make("btom", belief="probabilistic"), inference.SIS(seed=0))
    csv = pd.read_csv(out)
    assert csv.p_apple.tolist() == pytest.approx(post.p_apple.tolist(), abs=1e-9)
    assert csv.se.tolist() == pytest.approx(post.mc_se.tolist(), abs=1e-9)
    assert csv.particles.tolist() == post.particles.tolist()
    assert csv.se.max() > 0  # sampled, not exact throughout


def test_simulate_with_a_shipped_policy(tmp_path):
    from ppl_publicself import Episode
    from ppl_publicself.cli import main

    out = tmp_path / "ep.json"
    assert main(["simulate", "--seed", "7", "--policy", "pi_p", "--out", str(out)]) == 0
    ep = Episode.load(out)
    assert ep.policy == "pi_p" and ep.target == "pear"


def test_cli_and_reproduction_agree_on_the_particle_count():
    from ppl_publicself import cli
    from ppl_publicself.paper import reproduce

    assert cli.REPRODUCTION_PARTICLES == reproduce.REPRODUCTION_PARTICLES
