"""The experiment site: frames aligned with the posterior rows, the arrow, the manifest, the page's
files, the build's checks, and the command line (build, serve's refusals, export)."""

from __future__ import annotations

import csv
import json

import numpy as np
from PIL import Image

from ppl_publicself import inference, models
from ppl_publicself.cli import main
from ppl_publicself.paper.episodes import SHIPPED, shipped_episode
from ppl_publicself.study import ALIGNMENT, build_site, load_manifest, practice_episode
from ppl_publicself.study.stimuli import SCALE, observer_frame, shipped_key, stimulus_id


def _red(img: np.ndarray) -> int:
    """Pixels of the arrow's red (apples are a darker, less saturated red)."""
    r, g, b = (img[..., i].astype(int) for i in range(3))
    return int(((r == 220) & (g == 20) & (b == 30)).sum())


def test_manifest_ties_every_frame_to_a_posterior_row(site):
    m = load_manifest(site)
    key = shipped_key()
    assert m["alignment"] == ALIGNMENT and [key[e["name"]] for e in m["episodes"]] == list(SHIPPED)
    assert "target" not in json.dumps(m)  # the page is public to its participants
    for e in m["episodes"]:
        ep = shipped_episode(key[e["name"]])
        post = inference.infer(ep, models.make("publicself"), inference.Enumeration())
        assert e["n_steps"] == len(ep.actions) == len(post)  # one trial per posterior row
        sees = ep.flags("observer_sees_actor")
        assert [f["step"] for f in e["frames"]] == list(range(len(post)))
        for f in e["frames"]:
            t = f["step"]
            assert f["pose"] == t + 1 and f["actor_visible"] == bool(sees[t + 1])
            assert f["action_observed"] == bool(post.action_observed[t])  # the model's own flag
            assert (site / f["image"]).is_file()
        assert (site / e["start"]["image"]).is_file() and e["spawn_in_sight"] == bool(sees[0])
    assert m["practice"]["name"] == "practice" and m["practice"]["n_steps"] == len(practice_episode().actions)
    assert m["n_trials"] == sum(len(shipped_episode(n).actions) for n in SHIPPED)


def test_frames_are_the_observer_view_after_each_action_with_the_arrow_at_spawn(site):
    m = load_manifest(site)
    ep = shipped_episode("simple_pi_a")
    e = next(e for e in m["episodes"] if e["name"] == stimulus_id(ep))
    x0, x1, y0, y1 = ep.config.area_bounds()
    for f in e["frames"][:3]:
        img = np.asarray(Image.open(site / f["image"]).convert("RGB"))
        assert img.shape == ((y1 - y0) * SCALE, (x1 - x0) * SCALE, 3)  # bigger than the 24-pixel figure panels
        expect = observer_frame(ep.config, ep.scenario, ep.poses[f["step"] + 1], arrow=f["arrow"])
        assert (img == expect).all()  # the world after action t, pixel for pixel
    first = np.asarray(Image.open(site / e["frames"][0]["image"]).convert("RGB"))
    later = np.asarray(Image.open(site / e["frames"][1]["image"]).convert("RGB"))
    assert e["spawn_in_sight"] and e["frames"][0]["arrow"] and _red(first) > 200 and _red(later) == 0
    start = np.asarray(Image.open(site / e["start"]["image"]).convert("RGB"))
    assert _red(start) > 200
    unseen = next(e for e in m["episodes"] if not e["spawn_in_sight"])  # misleading_pi_a starts out of sight
    assert not any(f["arrow"] for f in unseen["frames"])
    assert _red(np.asarray(Image.open(site / unseen["start"]["image"]).convert("RGB"))) == 0


def test_site_holds_the_page_and_vendored_jspsych_with_licences(site):
    for name in ("index.html", "experiment.js", "experiment.css", "manifest.js", "field.png",
                 "vendor/jspsych.min.js", "vendor/jspsych.css", "vendor/plugin-html-slider-response.min.js",
                 "vendor/LICENSE-jsPsych.txt", "vendor/VENDORED.md"):
        assert (site / name).is_file(), name
    html = (site / "index.html").read_text()
    assert "http://" not in html and "https://" not in html  # nothing fetched at run time
    js = (site / "experiment.js").read_text()
    assert "require_movement: true" in js and "allow_backward: false" in js
    for key in ("PROLIFIC_PID", "workerId", "urlQueryParameters", "api/health", "api/trials"):
        assert key in js
    m = json.loads((site / "manifest.js").read_text().split("=", 1)[1].rstrip().rstrip(";"))
    assert m == load_manifest(site)
    with Image.open(site / "field.png") as im:
        assert im.size[0] > 900


def test_build_with_extra_episode_and_refusals(tmp_path, capsys):
    ep_path = tmp_path / "extra_one.json"
    practice_episode().save(ep_path)  # any episode file will do
    out = tmp_path / "site"
    assert main(["experiment", "build", "--out", str(out), "--episodes", str(ep_path), "--no-shipped"]) == 0
    m = load_manifest(out)
    ep_id = stimulus_id(practice_episode())
    assert [e["name"] for e in m["episodes"]] == [ep_id]
    assert f"1 episodes (extra_one as {ep_id})" in capsys.readouterr().out
    # a rebuild replaces the site whole; a folder with other files is refused
    assert main(["experiment", "build", "--out", str(out), "--episodes", str(ep_path), "--no-shipped"]) == 0
    (out / "notes.txt").write_text("mine")
    assert main(["experiment", "build", "--out", str(out), "--episodes", str(ep_path), "--no-shipped"]) == 2
    assert "notes.txt" in capsys.readouterr().err and (out / "notes.txt").exists()
    bad = tmp_path / "bad name!.json"
    bad.write_text(ep_path.read_text())
    assert main(["experiment", "build", "--out", str(tmp_path / "s2"), "--episodes", str(bad), "--no-shipped"]) == 2
    err = capsys.readouterr().err
    assert "--episodes" in err and "rename the file" in err and not (tmp_path / "s2").exists()
    assert main(["experiment", "build", "--out", str(tmp_path / "s3"), "--episodes", str(ep_path), str(ep_path),
                 "--no-shipped"]) == 2
    assert "two episodes have this name" in capsys.readouterr().err


def test_serve_and_export_refuse_clearly(site, tmp_path, capsys):
    assert main(["experiment", "serve", str(tmp_path), "--db", str(tmp_path / "db.sqlite"), "--port", "0"]) == 2
    assert "no manifest.json" in capsys.readouterr().err
    assert main(["experiment", "serve", str(site), "--db", str(site / "db.sqlite"), "--port", "0"]) == 2
    assert "inside the site folder" in capsys.readouterr().err and not (site / "db.sqlite").exists()
    assert main(["experiment", "serve", str(site), "--db", "x.sqlite", "--port", "70000"]) == 2
    assert "--port" in capsys.readouterr().err
    assert main(["experiment", "export", "--db", str(tmp_path / "none.sqlite"), "--out", str(tmp_path / "j.csv")]) == 2
    assert "no such database file" in capsys.readouterr().err
    junk = tmp_path / "junk.sqlite"
    junk.write_text("not a database")
    assert main(["experiment", "export", "--db", str(junk), "--out", str(tmp_path / "j.csv")]) == 2
    assert "not a study database" in capsys.readouterr().err and not (tmp_path / "j.csv").exists()


def test_export_csv_columns_and_practice_apart(site, tmp_path, capsys):
    from ppl_publicself.study import TrialStore, validate_trials
    from ppl_publicself.study.stimuli import steps_by_episode

    eps, prac = steps_by_episode(load_manifest(site))
    db = tmp_path / "study.sqlite"
    with TrialStore(db) as store:
        store.add(validate_trials([{"participant": "a,b", "episode": stimulus_id(shipped_episode("blind_pi_p")),
                                    "step": 2, "p_apple": 0.25,
                                    "rt_ms": 812.5, "order": 2, "order_seed": 9},
                                   {"participant": "a,b", "episode": "practice", "step": 0, "p_apple": 1,
                                    "rt_ms": 3, "practice": True}], eps, prac))
    out = tmp_path / "judgments.csv"
    assert main(["experiment", "export", "--db", str(db), "--out", str(out)]) == 0
    assert "1 judgments" in capsys.readouterr().out
    rows = list(csv.reader(out.read_text().splitlines()))
    assert rows[0] == ["participant", "episode", "step", "p_apple", "rt_ms", "order", "order_seed", "started_at",
                       "answered_at", "received_at", "source"]
    assert rows[1][:7] == ["a,b", "blind_pi_p", "2", "0.25", "812.5", "2", "9"] and rows[1][9]  # the name back
    # beside it, its data dictionary (Psych-DS style): every column once, strict JSON
    side = tmp_path / "judgments_dictionary.json"
    d = json.loads(side.read_text(), parse_constant=lambda c: (_ for _ in ()).throw(ValueError(c)))
    assert d["@type"] == "Dataset" and [v["name"] for v in d["variableMeasured"]] == rows[0]
    p_apple = next(v for v in d["variableMeasured"] if v["name"] == "p_apple")
    assert (p_apple["minValue"], p_apple["maxValue"]) == (0, 1)
    assert main(["experiment", "export", "--db", str(db), "--out", str(out), "--practice"]) == 0
    assert list(csv.reader(out.read_text().splitlines()))[1][:4] == ["a,b", "practice", "0", "1"]


def test_package_data_ships_the_page():
    """The wheel's package data names the page and the vendored files (pyproject.toml)."""
    import tomllib
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    data = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["ppl_publicself"]
    import fnmatch

    assets = root / "ppl_publicself" / "study" / "assets"
    for f in assets.rglob("*"):
        if f.is_file():
            rel = f.relative_to(root / "ppl_publicself").as_posix()
            assert any(fnmatch.fnmatch(rel, pat) for pat in data), rel


def test_nothing_a_participant_can_read_names_the_target_or_the_policy(site):
    """Frame URLs, the public manifest (and its script) and the folders' names hold opaque ids:
    no 'apple', 'pear', 'pi_a' or 'pi_p' (the practice episode and the question's wording aside,
    which name the fruits, not the target). The ids map back through the episode files."""
    m = load_manifest(site)
    words = ("apple", "pear", "pi_a", "pi_p")
    urls = [e["start"]["image"] for e in m["episodes"]] + [f["image"] for e in m["episodes"] for f in e["frames"]]
    assert urls and not any(w in u for u in urls for w in words)
    public = json.dumps(m["episodes"])
    assert not any(w in public for w in words), [w for w in words if w in public]
    assert sorted(p.name for p in (site / "frames").iterdir()) == sorted([e["name"] for e in m["episodes"]] +
                                                                        ["practice"])
    assert {shipped_key()[e["name"]] for e in m["episodes"]} == set(SHIPPED)
    assert "policy" not in m["episodes"][0]
