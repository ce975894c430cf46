"""The JATOS study archive: its structure (a ``.jas`` of JATOS's format version 3 beside the
assets folder), the same identity when built twice, and a run of its page in headless Chromium
against a stub of ``jatos.js`` that records what the page submits: every one of the 90 trials
once, the session events with Prolific's ids, and the end with the completion URL."""

from __future__ import annotations

import json
import threading
import zipfile
from functools import partial
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer

import pytest
from test_browser import _DRIVER, _browser_or_skip, driver_opts

from ppl_publicself.cli import main

DONE = "https://app.prolific.com/submissions/complete?cc=JATOS42"

STUB = """
window.__jatos = {lines: [], ended: null, appended: 0};
window.jatos = {
  urlQueryParameters: {},
  onLoad: function (cb) { setTimeout(cb, 0); },
  appendResultData: function (s) {
    window.__jatos.appended += 1;
    if (window.__jatos.appended % 17 === 0) return Promise.reject(new Error("a dropped request"));  // retried
    window.__jatos.lines.push(s); return Promise.resolve();
  },
  endStudyAndRedirect: function (url, ok, msg) { window.__jatos.ended = {url: url, ok: ok, msg: msg}; return Promise.resolve(); },
  endStudy: function (ok, msg) { window.__jatos.ended = {url: null, ok: ok, msg: msg}; return Promise.resolve(); }
};
"""


def _build(tmp_path, name="study.jzip"):
    cfg = tmp_path / "study.json"
    cfg.write_text(json.dumps({"min_ms_per_frame": 0, "completion": {"url": DONE, "code": None}}))
    out = tmp_path / name
    assert main(["experiment", "build", "--target", "jatos", "--out", str(out), "--config", str(cfg)]) == 0
    return out


@pytest.fixture(scope="module")
def archive(tmp_path_factory):
    return _build(tmp_path_factory.mktemp("jatos"))


def test_the_archive_holds_a_jas_and_the_site_and_keeps_its_identity(archive, tmp_path, capsys):
    out = archive
    with zipfile.ZipFile(out) as z:
        names = z.namelist()
        jas_names = [n for n in names if n.endswith(".jas")]
        assert len(jas_names) == 1 and "/" not in jas_names[0]
        jas = json.loads(z.read(jas_names[0]))
        d = jas["data"]
        assert jas["version"] == "3"
        assert {"uuid", "title", "dirName", "componentList", "batchList"} <= set(d)
        assert jas_names[0] == f"{d['dirName']}.jas" and d["endRedirectUrl"] == DONE
        comp = d["componentList"][0]
        assert comp["htmlFilePath"] == "index.html" and comp["reloadable"] and comp["active"]
        assert d["batchList"][0]["allowedWorkerTypes"] and d["batchList"][0]["active"]
        assert all(n == jas_names[0] or n.startswith(d["dirName"] + "/") for n in names)
        for f in ("index.html", "experiment.js", "manifest.json", "manifest.js", "vendor/jspsych.min.js"):
            assert f"{d['dirName']}/{f}" in names, f
        manifest = json.loads(z.read(f"{d['dirName']}/manifest.json"))
        assert sum(1 for n in names if "/frames/ep-" in n) == manifest["n_trials"] + len(manifest["episodes"])
    again = _build(tmp_path, "again.jzip")
    assert "a JATOS study archive" in capsys.readouterr().out
    with zipfile.ZipFile(again) as z:
        assert json.loads(z.read(jas_names[0])) == jas  # the same study: JATOS updates it on re-import
    assert main(["experiment", "build", "--target", "jatos", "--out", str(tmp_path / "study.zip")]) == 2
    assert ".jzip" in capsys.readouterr().err


def test_the_page_in_jatos_submits_every_trial_once_through_jatos_js(archive, tmp_path):
    exe, sync_playwright = _browser_or_skip()
    out = archive
    root = tmp_path / "jatos_root"
    with zipfile.ZipFile(out) as z:
        jas = json.loads(z.read(next(n for n in z.namelist() if n.endswith(".jas"))))
        z.extractall(root / "publix")
    dir_name = jas["data"]["dirName"]
    manifest = json.loads((root / "publix" / dir_name / "manifest.json").read_text())
    httpd = ThreadingHTTPServer(("127.0.0.1", 0), partial(_Quiet, directory=str(root)))
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    base = f"http://127.0.0.1:{httpd.server_address[1]}/"
    outside = []
    answers = {e["name"]: {t: (13 * t + 7) % 101 for t in range(e["n_steps"])} for e in manifest["episodes"]}
    answers[manifest["practice"]["name"]] = {t: 50 for t in range(manifest["practice"]["n_steps"])}
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=exe, args=["--no-sandbox"])
            try:
                page = browser.new_page()
                page.route("**/jatos.js", lambda route: route.fulfill(status=200, body=STUB,
                                                                      content_type="application/javascript"))
                page.route("**/*", lambda route: route.fallback() if route.request.url.startswith(base)
                           else (outside.append(route.request.url), route.abort()))
                page.goto(f"{base}publix/{dir_name}/index.html?PROLIFIC_PID=jp1&STUDY_ID=st9&SESSION_ID=se9")
                res = page.evaluate(_DRIVER, [answers, driver_opts(manifest)])
                assert res["status"]["mode"] == "jatos" and not res["status"]["refused"]
                page.wait_for_function("window.__jatos.ended !== null", timeout=20_000)
                got = page.evaluate("window.__jatos")
            finally:
                browser.close()
    finally:
        httpd.shutdown()
        httpd.server_close()
    lines = [json.loads(s) for s in got["lines"]]
    trials = [x["data"] for x in lines if x["kind"] == "trial"]
    assert len(trials) == manifest["n_trials"] == 90
    assert len({(t["episode"], t["step"]) for t in trials}) == 90  # each once, though some sends failed first
    assert got["appended"] > len(got["lines"])  # (the stub dropped every 17th: they were sent again)
    events = {x["data"]["event"]: x["data"]["data"] for x in lines if x["kind"] == "event"}
    assert events["consent"]["study_id"] == "st9" and events["consent"]["session_id"] == "se9"
    assert events["complete"]["answered"] == 90
    assert got["ended"] == {"url": DONE, "ok": True, "msg": "finished"}
    assert not outside


class _Quiet(SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass
