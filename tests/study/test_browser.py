"""The whole experiment in headless Chromium: build, serve, two scripted participants, export.

One participant answers round(100 x PublicSelf's deterministic posterior P(apple) + seeded
noise) at every frame, the other at random. The database must hold exactly one row per frame per
participant, with the answers given, in the order drawn from each participant's recorded seed,
and ``export`` must give the same rows. The exported CSV (``study["csv"]``) is what ``publicself
compare`` reads.

Chromium is Debian's ``chromium`` (or ``$PUBLICSELF_CHROMIUM``), driven by Playwright's Python
API through ``executable_path``. Without either the test is skipped with a plain message, except
when the environment variable ``CI`` is set to anything other than ``local`` (``.ci/run``): there a
missing browser fails the test. (The Makefile's ``make test`` passes ``CI=local`` unless ``CI`` is
already set, so a local ``make test`` says plainly what it skipped.)

With ``PUBLICSELF_SCREENSHOTS=FOLDER`` the screenshots of the instruction page and of a trial are
also written there (``docs/experiment_instructions.png``, ``docs/experiment_trial.png``).
"""

from __future__ import annotations

import csv
import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from ppl_publicself import inference, models
from ppl_publicself.paper.episodes import shipped_episode
from ppl_publicself.study import LabServer, TrialStore, episode_order, export_csv
from ppl_publicself.study.stimuli import shipped_key

KEY = shipped_key()  # the sites' opaque episode ids -> the shipped episodes' names
ID = {name: i for i, name in KEY.items()}

SEEDS = {"sim_curve": 11, "sim_random": 12}  # the order seeds the two participants' URLs pass
NOISE_SD = 5.0  # slider units
DEADLINE_S = 90  # the whole run of one participant
VIEWPORT = {"width": 1000, "height": 1000}


def _browser_or_skip():
    """The Chromium executable and Playwright's sync API, else skip (fail under CI)."""
    ci = os.environ.get("CI", "")

    def missing(why: str):
        if ci and ci != "local":
            pytest.fail(f"{why}; CI={ci!r}, where this test must run: install chromium "
                        "(apt-get install -y chromium) and playwright (pip install playwright)")
        pytest.skip(f"{why}; the browser test did not run (install chromium and playwright to run it)")

    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        missing("Playwright (the Python package) is not installed")
    exe = os.environ.get("PUBLICSELF_CHROMIUM") or next(
        (p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None)
    if not exe or not Path(exe).exists():
        missing("no chromium found (looked for $PUBLICSELF_CHROMIUM, chromium, chromium-browser, google-chrome)")
    return exe, sync_playwright


_DRIVER = """
async ([answers, opts]) => {
  const t0 = performance.now(), sleep = ms => new Promise(r => setTimeout(r, ms));
  const late = () => performance.now() - t0 > opts.deadlineMs;
  const gone = async el => { while (el.isConnected) { if (late()) throw new Error("a screen did not end"); await sleep(2); } };
  const quiz = (opts.quiz || []).slice();
  let screens = 0;
  while (!(window.publicselfStatus && window.publicselfStatus.done)) {
    if (late()) throw new Error("timed out after " + screens + " screens");
    if (opts.stopScreens && screens >= opts.stopScreens) return {paused: "screens", screens: screens};
    if (screens > opts.maxScreens) throw new Error("more screens than the experiment has");
    if (opts.stopAfter !== undefined && window.publicselfStatus.answered >= opts.stopAfter) {
      return {paused: "answered", screens: screens, status: window.publicselfStatus};
    }
    const slider = document.getElementById("jspsych-html-slider-response-response");
    const check = document.querySelector(".ps-catch");
    if (slider && check) {  // an attention check: what it asks (or, with opts.failCatch, not)
      const next = document.getElementById("jspsych-html-slider-response-next");
      slider.value = opts.failCatch ? "40" : check.dataset.target;
      slider.dispatchEvent(new Event("input", {bubbles: true}));
      slider.dispatchEvent(new Event("change", {bubbles: true}));
      while (next.disabled) { if (late()) throw new Error("an attention check never let go"); await sleep(10); }
      next.click(); screens++; await gone(next); continue;
    }
    if (slider) {
      const f = document.querySelector(".ps-frame"), ep = f.dataset.episode, step = Number(f.dataset.step);
      if (opts.pauseAt && ep === opts.pauseAt[0] && step === opts.pauseAt[1] && !window.__psPaused) {
        window.__psPaused = true;
        return {paused: "frame", screens: screens};
      }
      const given = (answers[ep] || {})[step];
      if (given === undefined) throw new Error("no answer for " + ep + " step " + step);
      const v = f.dataset.reversed ? 100 - given : given;  // a reversed slider: the same belief
      const next = document.getElementById("jspsych-html-slider-response-next");
      if (!next.disabled) throw new Error("Continue was enabled before the slider was touched");
      while (slider.disabled) { if (late()) throw new Error("the frame never loaded"); await sleep(20); }
      slider.value = String(v);
      slider.dispatchEvent(new Event("input", {bubbles: true}));
      slider.dispatchEvent(new Event("change", {bubbles: true}));
      const moved = performance.now();
      while (next.disabled) {
        if (performance.now() - moved > 5000) throw new Error("Continue stayed disabled after the slider was moved");
        await sleep(10);
      }
      next.click(); screens++; await gone(next); continue;
    }
    const multi = document.getElementById("jspsych-survey-multi-choice_form");
    if (multi) {
      const comprehension = !!document.querySelector(".jspsych-survey-multi-choice-preamble h3");
      const picks = comprehension ? quiz.shift() : null;
      if (comprehension && !picks) throw new Error("a comprehension check more often than the test planned");
      multi.querySelectorAll(".jspsych-survey-multi-choice-question").forEach((q, i) => {
        const radios = q.querySelectorAll("input[type=radio]");
        radios[picks ? picks[i] : 0].click();
      });
      const b = document.getElementById("jspsych-survey-multi-choice-next");
      b.click(); screens++; await gone(b); continue;
    }
    const text = document.getElementById("jspsych-survey-text-form");
    if (text) {
      text.querySelectorAll("input, textarea").forEach(el => { if (el.type !== "submit") el.value = "41"; });
      const b = document.getElementById("jspsych-survey-text-next");
      b.click(); screens++; await gone(b); continue;
    }
    const instr = document.getElementById("jspsych-instructions-next");
    if (instr && opts.pauseAtInstructions && document.getElementById("ps-field") && !window.__psInstr) {
      window.__psInstr = true;
      return {paused: "instructions", screens: screens};
    }
    const btn = instr || document.querySelector("#jspsych-html-button-response-btngroup button");
    if (btn) {
      if (opts.decline && document.querySelectorAll("#jspsych-html-button-response-btngroup button").length === 2 &&
          !instr) { const d = document.querySelectorAll("#jspsych-html-button-response-btngroup button")[1];
                    d.click(); screens++; await sleep(200); continue; }
      btn.click(); screens++; await gone(btn); continue;
    }
    await sleep(5);
  }
  return {paused: false, screens: screens, status: window.publicselfStatus};
}
"""


def quiz_answers(manifest, wrong_first: bool = False) -> list:
    """The option indices a scripted participant picks on the comprehension check, per try."""
    qs = manifest["study"]["comprehension"]["questions"]
    right = [q["answer"] for q in qs]
    wrong = [(q["answer"] + 1) % len(q["options"]) for q in qs]
    return [wrong, right] if wrong_first else [right]


def driver_opts(manifest, **kw) -> dict:
    opts = {"quiz": quiz_answers(manifest), "maxScreens": manifest["n_trials"] + manifest["practice"]["n_steps"] +
            len(manifest["episodes"]) + 30, "deadlineMs": DEADLINE_S * 1000}
    opts.update(kw)
    return opts


def _answers(manifest, curves, who: str) -> dict:
    """The slider values (0-100) participant ``who`` gives: ``{episode: {step: value}}``."""
    rng = np.random.default_rng(SEEDS[who])
    out = {}
    for e in manifest["episodes"]:
        T = e["n_steps"]
        if who == "sim_curve":
            v = np.rint(100 * curves[e["name"]] + rng.normal(0, NOISE_SD, T))
        else:
            v = rng.integers(0, 101, T)
        out[e["name"]] = {int(t): int(np.clip(v[t], 0, 100)) for t in range(T)}
    out[manifest["practice"]["name"]] = {t: 50 + 10 * t for t in range(manifest["practice"]["n_steps"])}
    return out


def _run_participant(page, url, answers, manifest, shots: Path | None):
    """One participant from the first page to the last; screenshots of the instructions and of
    the first trial of simple_pi_a into ``shots`` when given."""
    page.goto(url)
    res = page.evaluate(_DRIVER, [answers, driver_opts(manifest, pauseAtInstructions=bool(shots))])
    if res["paused"] == "instructions":
        page.wait_for_function("document.getElementById('ps-field').complete", timeout=20_000)
        page.screenshot(path=str(shots / "experiment_instructions.png"), full_page=True)
        res = page.evaluate(_DRIVER, [answers, driver_opts(manifest, pauseAt=[ID["simple_pi_a"], 0])])
    if res["paused"] == "frame":  # the first trial of simple_pi_a: the slider touched (Continue enabled), then answered
        page.wait_for_function("document.querySelector('.ps-frame img').complete", timeout=20_000)
        move = """([v, click]) => { const s = document.getElementById('jspsych-html-slider-response-response');
                    s.value = String(v); s.dispatchEvent(new Event('input', {bubbles: true}));
                    s.dispatchEvent(new Event('change', {bubbles: true}));
                    if (click) document.getElementById('jspsych-html-slider-response-next').click(); }"""
        page.evaluate(move, [70, False])
        page.wait_for_function("!document.getElementById('jspsych-html-slider-response-next').disabled",
                               timeout=10_000)
        page.screenshot(path=str(shots / "experiment_trial.png"), full_page=True)
        page.evaluate(move, [answers[ID["simple_pi_a"]][0], True])
        res = page.evaluate(_DRIVER, [answers, driver_opts(manifest, quiz=[])])
    return res


@pytest.fixture(scope="module")
def browser_study(tmp_path_factory):
    """Build, serve and run the two scripted participants; the paths and what they answered.

    ``study["csv"]`` is the exported judgments (participant, episode, step, p_apple, ...), the
    input of ``publicself compare``."""
    exe, sync_playwright = _browser_or_skip()
    root = tmp_path_factory.mktemp("browser")
    from ppl_publicself.study import build_site

    site, db = root / "site", root / "study.sqlite"
    manifest = build_site(site, config={"min_ms_per_frame": 0})  # the guard is tested on its own
    curves = {e["name"]: inference.infer(shipped_episode(KEY[e["name"]]), models.make("publicself"),
                                         inference.Enumeration()).p_intention[:, 0]
              for e in manifest["episodes"]}
    shots_env = os.environ.get("PUBLICSELF_SCREENSHOTS")
    shots = Path(shots_env) if shots_env else root / "shots"
    shots.mkdir(parents=True, exist_ok=True)
    answers, results, seconds, outside = {}, {}, {}, []
    with LabServer(site, db, port=0).start() as lab, sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=exe, args=["--no-sandbox"])
        try:
            for who in SEEDS:
                answers[who] = _answers(manifest, curves, who)
                page = browser.new_page(viewport=VIEWPORT)
                errors = []
                page.on("pageerror", lambda e: errors.append(str(e)))
                page.route("**/*", lambda route: (route.continue_() if route.request.url.startswith(lab.url)
                                                  or route.request.url.startswith("data:")
                                                  else (outside.append(route.request.url), route.abort())))
                t0 = time.monotonic()
                results[who] = _run_participant(page, f"{lab.url}?participant={who}&seed={SEEDS[who]}",
                                                answers[who], manifest, shots if who == "sim_curve" else None)
                seconds[who] = time.monotonic() - t0
                assert not errors, errors
                page.close()
        finally:
            browser.close()
    csv_path = root / "judgments.csv"
    export_csv(db, csv_path)
    return {"site": site, "db": db, "csv": csv_path, "manifest": manifest, "curves": curves, "answers": answers,
            "results": results, "seconds": seconds, "shots": shots, "outside": outside}


def test_two_scripted_participants_one_row_per_frame(browser_study):
    s = browser_study
    manifest = s["manifest"]
    frames = {(e["name"], t) for e in manifest["episodes"] for t in range(e["n_steps"])}
    assert len(frames) == manifest["n_trials"] == 90
    assert not s["outside"], "the page fetched something from elsewhere"
    with TrialStore(s["db"], readonly=True) as store:
        rows, practice = store.rows(), store.rows(practice=True)
    assert len(rows) == 2 * len(frames)
    names = [e["name"] for e in manifest["episodes"]]
    for who, seed in SEEDS.items():
        st = s["results"][who]["status"]
        assert st["mode"] == "server" and st["participant"] == who and st["seed"] == seed
        assert st["sent"] == st["answered"] == len(frames) and not st["refused"] and st["unsent"] == 0
        mine = [r for r in rows if r["participant"] == who]
        assert {(r["episode"], r["step"]) for r in mine} == frames and len(mine) == len(frames)  # one row per frame
        order = episode_order(seed, names)
        assert st["order"] == order  # the page's shuffle is the documented one
        for r in mine:
            assert r["p_apple"] == pytest.approx(s["answers"][who][r["episode"]][r["step"]] / 100, abs=1e-12)
            assert r["order"] == order.index(r["episode"]) + 1 and r["order_seed"] == seed
            assert r["rt_ms"] >= 0 and r["started_at"] and r["answered_at"]
        assert sorted((r["episode"], r["step"]) for r in practice if r["participant"] == who) == \
            [("practice", t) for t in range(manifest["practice"]["n_steps"])]
    assert max(s["seconds"].values()) < DEADLINE_S


def test_export_gives_the_same_rows(browser_study):
    s = browser_study
    with TrialStore(s["db"], readonly=True) as store:
        rows = store.rows()
    with open(s["csv"], newline="") as fh:
        reader = csv.DictReader(fh)
        assert reader.fieldnames[:4] == ["participant", "episode", "step", "p_apple"]
        assert reader.fieldnames[4:6] == ["rt_ms", "order"]
        exported = list(reader)
    assert len(exported) == len(rows)
    for e, r in zip(exported, rows):  # the database holds the site's opaque ids, the export the names
        assert (e["participant"], ID[e["episode"]], int(e["step"])) == (r["participant"], r["episode"], r["step"])
        assert float(e["p_apple"]) == r["p_apple"] and 0 <= float(e["p_apple"]) <= 1
        assert float(e["rt_ms"]) == r["rt_ms"] and int(e["order"]) == r["order"]
    # the curve participant's answers follow the model (a sanity check of the data path; the
    # analysis, `publicself compare`, reads s["csv"])
    curve = [(float(e["p_apple"]), float(s["curves"][ID[e["episode"]]][int(e["step"])])) for e in exported
             if e["participant"] == "sim_curve"]
    a, b = np.array(curve).T
    assert np.corrcoef(a, b)[0, 1] > 0.95


def test_screenshots_were_taken(browser_study):
    from PIL import Image

    for name in ("experiment_instructions.png", "experiment_trial.png"):
        with Image.open(browser_study["shots"] / name) as im:
            assert im.size[0] >= VIEWPORT["width"] and im.size[1] >= 600


def test_offline_from_the_disk_saves_a_csv(browser_study, tmp_path, capsys):
    """The same folder opened from file:// (no server): the page saves a tidy CSV at the end,
    one row per frame, that ``compare`` reads as it reads an export."""
    exe, sync_playwright = _browser_or_skip()
    s = browser_study
    answers = s["answers"]["sim_random"]

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=exe, args=["--no-sandbox"])
        try:
            page = browser.new_page(viewport=VIEWPORT, accept_downloads=True)
            outside = []
            page.route("**/*", lambda route: (route.continue_() if route.request.url.startswith(("file://", "data:"))
                                              else (outside.append(route.request.url), route.abort())))
            page.goto((s["site"] / "index.html").as_uri() + "?PROLIFIC_PID=offline1&seed=5")
            with page.expect_download(timeout=DEADLINE_S * 1000) as dl:
                res = page.evaluate(_DRIVER, [answers, driver_opts(s["manifest"])])
            path = tmp_path / dl.value.suggested_filename
            dl.value.save_as(path)
        finally:
            browser.close()
    assert res["status"]["mode"] == "offline" and res["status"]["id_source"] == "PROLIFIC_PID"
    assert not outside
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert path.name == "publicself_offline1_5.csv"
    assert len(rows) == s["manifest"]["n_trials"]
    assert list(rows[0])[:4] == ["participant", "episode", "step", "p_apple"]
    order = episode_order(5, [e["name"] for e in s["manifest"]["episodes"]])
    for r in rows:
        assert r["participant"] == "offline1" and float(r["p_apple"]) == answers[r["episode"]][int(r["step"])] / 100
        assert int(r["order"]) == order.index(r["episode"]) + 1
        assert r["source"] == "experiment"
    # the saved file merges into a study database, once: a second import stores nothing new
    from ppl_publicself.cli import main

    db = tmp_path / "merged.sqlite"
    for new in (len(rows), 0):
        assert main(["experiment", "import", str(path), "--db", str(db), "--site", str(s["site"])]) == 0
        with TrialStore(db, readonly=True) as store:
            assert store.count() == len(rows)
        assert f"{new} new judgments" in capsys.readouterr().out
    with TrialStore(db, readonly=True) as store:
        got = {(r["episode"], r["step"]): r["p_apple"] for r in store.rows()}
    assert got == {(r["episode"], int(r["step"])): float(r["p_apple"]) for r in rows}


@pytest.mark.parametrize("ci, outcome", [("true", pytest.fail.Exception), ("1", pytest.fail.Exception),
                                         ("local", pytest.skip.Exception), ("", pytest.skip.Exception)])
def test_a_missing_browser_fails_under_ci_and_skips_plainly_elsewhere(monkeypatch, ci, outcome):
    monkeypatch.setenv("CI", ci)
    monkeypatch.setenv("PUBLICSELF_CHROMIUM", "/nonexistent/chromium")
    with pytest.raises(outcome) as info:
        _browser_or_skip()
    assert "chromium" in str(info.value)


def test_compare_recovers_the_scripted_participants(browser_study, tmp_path):
    """The analysis on what came through the browser: the participant who answered 100 x the
    deterministic PublicSelf curve plus noise correlates with it at r >= 0.95, the random one at
    |r| < 0.2; the data are labelled as recorded by the experiment."""
    import json

    from ppl_publicself.cli import main
    from ppl_publicself.study import compare_judgments
    from ppl_publicself.study.compare import Variant

    out = tmp_path / "comparison"
    res = compare_judgments(browser_study["csv"], out, variants=[Variant("publicself", "deterministic"),
                                                                  Variant("privateself", "deterministic")],
                            exclude=False, bootstrap=100, progress=False)
    per = res["per_participant"]
    pub = per[(per["model"] == "publicself") & (per["belief"] == "deterministic")].set_index("participant")["r"]
    print(f"per-participant r against deterministic PublicSelf: curve {pub['sim_curve']:.3f}, "
          f"random {pub['sim_random']:.3f}")
    assert pub["sim_curve"] >= 0.95
    assert abs(pub["sim_random"]) < 0.2
    assert res["data"]["data"] == "experiment"
    rows = json.loads((out / "summary.json").read_text())
    rows = rows["rows"] if isinstance(rows, dict) else rows
    assert {"model", "belief", "type", "episode", "r", "ci_low", "ci_high", "n"} <= set(rows[0])
    # and through the command line
    assert main(["compare", str(browser_study["csv"]), "--out", str(tmp_path / "cli"), "--models",
                 "publicself/deterministic", "--no-exclude", "--bootstrap", "50"]) == 0
    assert (tmp_path / "cli" / "summary.json").is_file() and (tmp_path / "cli" / "report.html").is_file()
