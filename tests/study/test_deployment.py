"""The study as real participants meet it, in headless Chromium against a lab server on 127.0.0.1:
consent, comprehension (failed once), practice, trials, end questions, debrief and the redirect
to the completion URL with Prolific's ids recorded; every screen at 1366 x 657 and 375 x 667; a
reload after 10 trials; a frame that fails to load; the server down for 30 s mid-run; a
participant who declines. Screenshots go to ``$PUBLICSELF_SCREENSHOTS`` when set (``docs/``)."""

from __future__ import annotations

import contextlib
import json
import os
import socket
import time
from pathlib import Path

import pytest
from test_browser import _DRIVER, _browser_or_skip, driver_opts, quiz_answers

from ppl_publicself.study import LabServer, TrialStore, build_site
from ppl_publicself.study.sessions import progress

WIDE = {"width": 1366, "height": 657}
NARROW = {"width": 375, "height": 667}
MIN_MS = 120  # the minimum time per frame in these tests (the default is 800 ms)

_SCREEN = """
() => {
  const q = s => document.querySelector(s), st = window.publicselfStatus || {};
  const vis = el => { const r = el.getBoundingClientRect(); return {top: r.top, bottom: r.bottom, left: r.left,
                                                                   right: r.right}; };
  let kind = null, button = null;
  if (q("#jspsych-html-slider-response-response")) { kind = "trial"; button = q("#jspsych-html-slider-response-next"); }
  else if (q("#jspsych-survey-multi-choice_form")) {
    kind = q(".jspsych-survey-multi-choice-preamble h3") ? "comprehension" : "questions";
    button = q("#jspsych-survey-multi-choice-next"); }
  else if (q("#jspsych-survey-text-form")) { kind = "questions"; button = q("#jspsych-survey-text-next"); }
  else if (q("#jspsych-instructions-next")) { kind = q("#ps-field") ? "instructions" : "instructions_task";
                                             button = q("#jspsych-instructions-next"); }
  else if (q("#ps-wrong")) { kind = "retry"; button = q("#jspsych-html-button-response-btngroup button"); }
  else if (q(".ps-frame")) { kind = "episode_start"; button = q("#jspsych-html-button-response-btngroup button"); }
  else if (q("#jspsych-html-button-response-btngroup button")) {
    const t = document.body.innerText;
    kind = t.includes("About this study") ? "debrief" : document.querySelectorAll(
      "#jspsych-html-button-response-btngroup button").length === 2 ? "consent" : "between";
    button = q("#jspsych-html-button-response-btngroup button"); }
  else if (q("#ps-final")) kind = "final";
  const imgs = [...document.querySelectorAll("img")].map(vis);
  return {kind: kind, button: button ? vis(button) : null, imgs: imgs, done: !!st.done,
          scrollWidth: document.documentElement.scrollWidth, width: window.innerWidth, height: window.innerHeight};
}
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def deployed(tmp_path_factory):
    exe, sync_playwright = _browser_or_skip()
    root = tmp_path_factory.mktemp("deploy")
    port = _free_port()
    done_url = f"http://127.0.0.1:{port}/completed.html?cc=C0DE42"
    site = root / "site"
    manifest = build_site(site, config={"min_ms_per_frame": MIN_MS, "completion": {"url": done_url, "code": "C0DE42"}})
    (site / "completed.html").write_text("<!doctype html><title>done</title><p id='done'>Study completed</p>")
    return {"exe": exe, "pw": sync_playwright, "root": root, "port": port, "site": site, "manifest": manifest,
            "done_url": done_url}


def _answers(manifest) -> dict:
    out = {e["name"]: {t: (37 * t + 11) % 101 for t in range(e["n_steps"])} for e in manifest["episodes"]}
    out[manifest["practice"]["name"]] = {t: 50 for t in range(manifest["practice"]["n_steps"])}
    return out


@contextlib.contextmanager
def _browser(d):
    """Headless Chromium for one test, closed (and its driver stopped) however the test ends."""
    pw = d["pw"]().start()
    try:
        browser = pw.chromium.launch(executable_path=d["exe"], args=["--no-sandbox"])
        try:
            yield browser
        finally:
            browser.close()
    finally:
        pw.stop()


def _page(browser, lab_url, viewport, outside):
    page = browser.new_page(viewport=viewport)
    page.on("dialog", lambda dlg: dlg.accept())  # the page asks before a reload leaves it
    page.route("**/*", lambda route: (route.continue_() if route.request.url.startswith(lab_url)
                                      or route.request.url.startswith("data:")
                                      else (outside.append(route.request.url), route.abort())))
    return page


def test_a_prolific_participant_from_consent_to_the_completion_redirect(deployed):
    d, m = deployed, deployed["manifest"]
    shots = Path(os.environ.get("PUBLICSELF_SCREENSHOTS") or d["root"] / "shots")
    shots.mkdir(parents=True, exist_ok=True)
    answers = _answers(m)
    db = d["root"] / "prolific.sqlite"
    outside: list[str] = []
    with _browser(d) as browser:
        seen: dict[str, dict] = {}
        with LabServer(d["site"], db, port=d["port"]).start() as lab:
            for viewport, tag in ((WIDE, "wide"), (NARROW, "narrow")):
                pid = f"pp_{tag}"
                page = _page(browser, lab.url, viewport, outside)
                page.goto(f"{lab.url}?PROLIFIC_PID={pid}&STUDY_ID=st123&SESSION_ID=se_{tag}")
                quiz = quiz_answers(m, wrong_first=True)
                deadline = time.monotonic() + 240
                while time.monotonic() < deadline:
                    page.wait_for_timeout(30)
                    s = page.evaluate(_SCREEN)
                    if s["kind"] is None and not s["done"]:
                        continue
                    kind = s["kind"] or "final"
                    if kind == "trial":  # its picture shown, before answering
                        page.wait_for_function("document.getElementById('ps-img').complete", timeout=20_000)
                    key = f"{tag}:{kind}"
                    if key not in seen:
                        seen[key] = s
                        page.screenshot(path=str(shots / f"deploy_{tag}_{kind}.png"))
                    if s["done"] and kind == "final":
                        break
                    if s["button"] is not None:
                        # on a laptop every screen's button is visible without scrolling; on a phone
                        # (scrolling down allowed) nothing is cut off at the sides
                        if tag == "wide":
                            assert s["button"]["bottom"] <= s["height"] and s["button"]["top"] >= 0, (key, s)
                        assert s["button"]["left"] >= 0 and s["button"]["right"] <= s["width"] + 1, (key, s)
                    assert s["scrollWidth"] <= s["width"] + 1, (key, s)
                    assert all(i["right"] <= s["width"] + 1 and i["left"] >= -1 for i in s["imgs"]), (key, s)
                    page.evaluate(_DRIVER, [answers, driver_opts(m, quiz=quiz[:1], stopScreens=1)])
                    if kind == "comprehension":
                        quiz = quiz[1:]
                page.wait_for_url(d["done_url"], timeout=20_000)  # the redirect to the completion URL
                assert page.locator("#done").inner_text() == "Study completed"
                page.close()
        kinds = {k.split(":")[1] for k in seen}
        assert {"consent", "instructions", "instructions_task", "comprehension", "retry", "episode_start", "trial",
                "questions", "debrief", "final"} <= kinds, kinds
    assert not outside, outside
    with TrialStore(db, readonly=True) as store:
        rows = store.rows()
        for tag in ("wide", "narrow"):
            pid = f"pp_{tag}"
            mine = [r for r in rows if r["participant"] == pid]
            assert len(mine) == m["n_trials"] == len({(r["episode"], r["step"]) for r in mine})
            ev = progress(store, pid)["events"]
            assert ev["consent"]["study_id"] == "st123" and ev["consent"]["session_id"] == f"se_{tag}"
            assert ev["consent"]["prolific_pid"] == pid and ev["consent"]["id_source"] == "PROLIFIC_PID"
            assert ev["comprehension"] == {"passed": True, "failures": 1}
            assert ev["questions"] == {"age": "41", "feedback": "41"}
            assert ev["complete"]["answered"] == m["n_trials"]
            assert all(r["rt_ms"] >= MIN_MS for r in mine), sorted(r["rt_ms"] for r in mine)[:5]  # the speed guard


def test_a_reload_after_ten_trials_resumes_at_the_eleventh_with_the_same_order(deployed):
    d, m = deployed, deployed["manifest"]
    answers = _answers(m)
    db = d["root"] / "reload.sqlite"
    outside: list[str] = []
    with _browser(d) as browser:
        with LabServer(d["site"], db, port=d["port"]).start() as lab:
            page = _page(browser, lab.url, WIDE, outside)
            page.goto(f"{lab.url}?PROLIFIC_PID=reloader&seed=77")
            res = page.evaluate(_DRIVER, [answers, driver_opts(m, stopAfter=10)])
            assert res["paused"] == "answered"
            before = res["status"]
            page.wait_for_function("window.publicselfStatus.unsent === 0", timeout=20_000)
            page.reload()
            page.wait_for_selector("#ps-resume", timeout=20_000)
            assert "answered 10 of 90" in page.locator("#ps-resume").inner_text()
            res = page.evaluate(_DRIVER, [answers, driver_opts(m, quiz=[])])  # no consent or check again
            after = res["status"]
            assert after["order"] == before["order"] and after["seed"] == before["seed"] == 77
            assert after["resumed"] and not after["refused"], after["refused"]  # no 409: nothing sent twice
    with TrialStore(db, readonly=True) as store:
        rows = store.rows()
    assert len(rows) == m["n_trials"] == len({(r["episode"], r["step"]) for r in rows})
    first = [r for r in rows if r["order"] == 1]
    assert all(r["participant"] == "reloader" for r in rows) and first
    assert not outside


def test_a_frame_that_fails_to_load_blocks_its_slider_until_it_loads(deployed):
    d, m = deployed, deployed["manifest"]
    answers = _answers(m)
    db = d["root"] / "broken.sqlite"
    outside: list[str] = []
    failed = []
    target = m["episodes"][0]["frames"][2]["image"]  # one frame of the first episode in the manifest
    with _browser(d) as browser:
        with LabServer(d["site"], db, port=d["port"]).start() as lab:
            page = _page(browser, lab.url, WIDE, outside)

            def flaky(route):
                if len(failed) < 3:
                    failed.append(route.request.url)
                    route.abort()
                else:
                    route.continue_()

            page.route(f"**/{target}*", flaky)
            page.goto(f"{lab.url}?PROLIFIC_PID=flaky&seed=3")
            page.evaluate(_DRIVER, [answers, driver_opts(m)])
    assert len(failed) == 3  # the preload and two retries failed; the third retry showed it
    ep, step = m["episodes"][0]["name"], 2
    with TrialStore(db, readonly=True) as store:
        row = next(r for r in store.rows() if r["episode"] == ep and r["step"] == step)
        assert store.count() == m["n_trials"]
    assert row["rt_ms"] >= 2 * 1500 - 200  # answered only once the picture came, two retries later


def test_the_server_down_for_thirty_seconds_loses_nothing_and_says_so(deployed):
    d, m = deployed, deployed["manifest"]
    answers = _answers(m)
    db = d["root"] / "outage.sqlite"
    outside: list[str] = []
    with _browser(d) as browser:
        lab = LabServer(d["site"], db, port=d["port"]).start()
        page = _page(browser, lab.url, WIDE, outside)
        page.goto(f"{lab.url}?PROLIFIC_PID=outage&seed=9")
        res = page.evaluate(_DRIVER, [answers, driver_opts(m, stopAfter=13)])
        page.wait_for_function("window.publicselfStatus.unsent === 0", timeout=20_000)
        lab.shutdown()
        t_down = time.monotonic()
        # answers go on while the current episode's frames are in hand; they wait in the queue
        order = res["status"]["order"]
        lens = {e["name"]: e["n_steps"] for e in m["episodes"]}
        done, k = 13, 0
        while done >= lens[order[k]]:
            done -= lens[order[k]]
            k += 1
        go_on = min(2, lens[order[k]] - done - 1)
        if go_on > 0:
            page.evaluate(_DRIVER, [answers, driver_opts(m, quiz=[], stopAfter=13 + go_on)])
        page.wait_for_function("document.getElementById('ps-status') && "
                               "document.getElementById('ps-status').className === 'ps-status-down'", timeout=20_000)
        text = page.locator("#ps-status").inner_text()
        assert "connection to the study server is down" in text and "Please go on" in text
        st = page.evaluate("window.publicselfStatus")
        assert st["unsent"] >= go_on and st["waiting"]  # the answers given while it was down, kept
        page.wait_for_timeout(max(0.0, 30.0 - (time.monotonic() - t_down)) * 1000)
        lab = LabServer(d["site"], db, port=d["port"]).start()  # back, on the same port and database
        try:
            res = page.evaluate(_DRIVER, [answers, driver_opts(m, quiz=[])])
            assert not res["status"]["refused"]
        finally:
            lab.shutdown()
    with TrialStore(db, readonly=True) as store:
        rows = store.rows()
        ev = progress(store, "outage")["events"]
    assert len(rows) == m["n_trials"] == len({(r["episode"], r["step"]) for r in rows})
    assert ev["complete"]["answered"] == m["n_trials"]


def test_a_participant_who_declines_ends_at_once_and_only_that_is_recorded(deployed):
    d, m = deployed, deployed["manifest"]
    db = d["root"] / "decline.sqlite"
    outside: list[str] = []
    with _browser(d) as browser:
        with LabServer(d["site"], db, port=d["port"]).start() as lab:
            page = _page(browser, lab.url, WIDE, outside)
            page.goto(f"{lab.url}?PROLIFIC_PID=nope")
            page.evaluate(_DRIVER, [{}, driver_opts(m, decline=True)])
            assert m["study"]["consent"]["declined"] in page.locator("#ps-final").inner_text()
            page.wait_for_function("window.publicselfStatus.unsent === 0", timeout=20_000)
            page.reload()  # and a reload shows the same end
            page.wait_for_selector("#ps-final", timeout=20_000)
            assert m["study"]["consent"]["declined"] in page.locator("#ps-final").inner_text()
    with TrialStore(db, readonly=True) as store:
        assert store.count() == 0 and store.count(practice=True) == 0
        assert progress(store, "nope")["events"] == {"declined": {}}
    assert json.dumps(m["study"]).count("declined") >= 1


def test_a_reversed_slider_stores_p_apple_and_attention_checks_are_counted(deployed):
    """With ``counterbalance_slider`` an odd seed sees 0 = surely an apple; what is stored is
    still P(apple). With ``catch_trials`` the checks come at episode starts and are counted."""
    d = deployed
    site = d["root"] / "site_cb"
    m = build_site(site, config={"min_ms_per_frame": 0, "counterbalance_slider": True, "catch_trials": 2})
    answers = _answers(m)
    outside: list[str] = []
    results = {}
    with _browser(d) as browser:
        with LabServer(site, d["root"] / "cb.sqlite", port=0).start() as lab:
            for pid, seed, fail in (("odd", 7, False), ("even", 8, True)):
                page = _page(browser, lab.url, WIDE, outside)
                page.goto(f"{lab.url}?PROLIFIC_PID={pid}&seed={seed}")
                results[pid] = page.evaluate(_DRIVER, [answers, driver_opts(m, failCatch=fail)])
                page.close()
            with TrialStore(lab.store.path, readonly=True) as store:
                rows = store.rows()
                ev = {pid: progress(store, pid)["events"] for pid in ("odd", "even")}
    for r in rows:  # the belief the participant meant, whichever way the slider ran
        assert r["p_apple"] == pytest.approx(answers[r["episode"]][r["step"]] / 100, abs=1e-12), r
    assert len(rows) == 2 * m["n_trials"]
    assert ev["odd"]["consent"]["slider_reversed"] is True and ev["even"]["consent"]["slider_reversed"] is False
    assert ev["odd"]["catch"] == {"passed": 2, "of": 2} and ev["even"]["catch"] == {"passed": 0, "of": 2}
    assert not outside


def test_more_attention_checks_than_episodes_allow_are_refused(tmp_path):
    from ppl_publicself.errors import InputError

    with pytest.raises(InputError, match="catch_trials = 6: at most 5"):
        build_site(tmp_path / "s", config={"catch_trials": 6})
    assert not (tmp_path / "s").exists()


def test_a_session_opened_in_one_browser_takes_no_writes_from_another(deployed):
    """The session token: a second browser (no storage of the first) with the same participant id
    is told to go on in the first and adds nothing; the first goes on."""
    d, m = deployed, deployed["manifest"]
    answers = _answers(m)
    db = d["root"] / "token.sqlite"
    outside: list[str] = []
    with _browser(d) as browser:
        with LabServer(d["site"], db, port=0).start() as lab:
            first = _page(browser, lab.url, WIDE, outside)
            first.goto(f"{lab.url}?PROLIFIC_PID=twice&seed=4")
            first.evaluate(_DRIVER, [answers, driver_opts(m, stopAfter=3)])
            first.wait_for_function("window.publicselfStatus.unsent === 0", timeout=20_000)
            other = browser.new_context().new_page()  # another browser: its own storage
            other.goto(f"{lab.url}?PROLIFIC_PID=twice&seed=4")
            other.wait_for_selector("#ps-final", timeout=20_000)
            assert "started in another browser" in other.locator("#ps-final").inner_text()
            assert other.evaluate("window.publicselfStatus.mode") == "elsewhere"
            with TrialStore(db, readonly=True) as store:
                before = store.count()
            res = first.evaluate(_DRIVER, [answers, driver_opts(m, quiz=[])])
            assert not res["status"]["refused"]
            with TrialStore(db, readonly=True) as store:
                assert before == 3 and store.count() == m["n_trials"]
