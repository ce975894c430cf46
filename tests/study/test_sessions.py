"""The study configuration and the session events, without a browser: checked fields, one-line
refusals, idempotent events, what a reloaded page is told, and the sessions export."""

from __future__ import annotations

import csv
import json

import pytest
from _lab import ID, post, request, trial

from ppl_publicself.cli import main
from ppl_publicself.study.config import DEFAULT_CONFIG, check_config


def event(participant="p1", name="consent", **data):
    return {"participant": participant, "event": name, "data": data}


def _post_event(port, body, token=None):
    headers = {"Content-Type": "application/json", **({"X-Session-Token": token} if token else {})}
    return request(port, "POST", "/api/session", json.dumps(body), headers)


def _post_trial(port, t, token=None):
    headers = {"Content-Type": "application/json", **({"X-Session-Token": token} if token else {})}
    return request(port, "POST", "/api/trials", json.dumps(t), headers)


BAD_CONFIGS = [
    ({"title": ""}, "title"),
    ({"duration_minutes": 0}, "duration_minutes = 0"),
    ({"consent": {"paragraphs": []}}, "consent.paragraphs"),
    ({"consent": {"agree": 5}}, "consent.agree = 5"),
    ({"comprehension": {"attempts": 0}}, "comprehension.attempts = 0"),
    ({"comprehension": {"questions": [{"prompt": "p", "options": ["a", "b"], "answer": 2}]}},
     "comprehension.questions[0].answer = 2"),
    ({"comprehension": {"questions": [{"prompt": "p", "options": ["a"], "answer": 0}]}},
     "comprehension.questions[0].options"),
    ({"min_ms_per_frame": -1}, "min_ms_per_frame = -1"),
    ({"min_ms_per_frame": 1.5}, "min_ms_per_frame = 1.5"),
    ({"questions": [{"name": "age", "prompt": "a"}, {"name": "age", "prompt": "b"}]}, "questions[1].name = 'age'"),
    ({"completion": {"url": "http://example.org/done"}}, "completion.url"),
    ({"completion": {"url": "javascript:alert(1)"}}, "completion.url"),
    ({"completion": {"code": "has space"}}, "completion.code"),
    ({"colour": "red"}, "config.colour"),
]


@pytest.mark.parametrize("cfg, words", BAD_CONFIGS, ids=[w for _, w in BAD_CONFIGS])
def test_a_bad_configuration_is_one_line_naming_the_field(tmp_path, capsys, cfg, words):
    path = tmp_path / "study.json"
    path.write_text(json.dumps(cfg))
    out = tmp_path / "site"
    assert main(["experiment", "build", "--out", str(out), "--config", str(path)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err and words in err, err
    assert str(path) in err and not out.exists()


def test_the_defaults_are_a_valid_configuration_and_missing_sections_take_them():
    assert check_config({}) == check_config(DEFAULT_CONFIG)
    cfg = check_config({"completion": {"code": "ABC-1"}, "min_ms_per_frame": 0})
    assert cfg["completion"] == {"url": None, "code": "ABC-1"} and cfg["min_ms_per_frame"] == 0
    assert cfg["consent"] == DEFAULT_CONFIG["consent"]


def test_events_are_stored_once_and_a_reloaded_page_is_told_what_is_there(lab):
    consent = event(agreed=True, study_id="st1", session_id="se1", prolific_pid="p1", screen=[1366, 768])
    status, first = _post_event(lab.port, consent)
    assert status == 200 and first["stored"] == 1 and len(first["token"]) >= 20  # the session's token, once
    token = first["token"]
    assert _post_event(lab.port, consent, token)[1] == {"ok": True, "stored": 0, "repeats": 1}  # idempotent, no token
    other = event(agreed=True, study_id="st2")
    status, body = _post_event(lab.port, other, token)
    assert status == 409 and "first is kept" in body["error"]
    assert _post_trial(lab.port, trial(step=3, order_seed=42), token)[0] == 200
    status, prog = request(lab.port, "GET", "/api/progress?participant=p1")
    assert status == 200 and prog["trials"] == [[ID["simple_pi_a"], 3]] and prog["order_seed"] == 42
    assert prog["events"]["consent"]["study_id"] == "st1" and prog["session_open"] and token not in json.dumps(prog)
    assert request(lab.port, "GET", "/api/progress?participant=nobody")[1]["trials"] == []
    assert request(lab.port, "GET", "/api/progress")[0] == 400


BAD_EVENTS = [
    ({"participant": "p1", "event": "consent"}, "exactly participant, event and data"),
    (event(name="hacked"), "event"),
    (event(participant=" p1"), "participant"),
    ({"participant": "p1", "event": "consent", "data": [1]}, "data"),
    (event(x="y" * 3000), "data.x"),
    (event(x={"nested": 1}), "data.x"),
    ({"participant": "p1", "event": "questions", "data": {str(i): i for i in range(60)}}, "data"),
]


@pytest.mark.parametrize("body, field", BAD_EVENTS, ids=[f for _, f in BAD_EVENTS])
def test_a_bad_event_is_refused_and_stores_nothing(lab, body, field):
    status, answer = _post_event(lab.port, body)
    assert status == 400 and answer["field"].startswith(field.split()[0]) or field in answer["error"], answer
    assert request(lab.port, "GET", "/api/progress?participant=p1")[1]["events"] == {}


def test_export_sessions_writes_one_row_per_field(lab, tmp_path, capsys):
    token = _post_event(lab.port, event(agreed=True, study_id="st1", session_id=None, screen=[375, 667]))[1]["token"]
    assert _post_event(lab.port, event(name="comprehension", passed=True, failures=1), token)[0] == 200
    out = tmp_path / "sessions.csv"
    assert main(["experiment", "export", "--db", str(lab.store.path), "--out", str(out), "--sessions"]) == 0
    with out.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    got = {(r["event"], r["field"]): r["value"] for r in rows}
    assert got[("consent", "study_id")] == "st1" and got[("consent", "session_id")] == ""
    assert got[("consent", "screen")] == "[375, 667]" and got[("comprehension", "passed")] == "true"
    assert got[("comprehension", "failures")] == "1" and {r["participant"] for r in rows} == {"p1"}
    assert token not in out.read_text() and "_token" not in out.read_text()  # the token is never exported
    assert main(["experiment", "export", "--db", str(lab.store.path), "--out", str(out), "--sessions",
                 "--practice"]) == 2


def _page_csv(rows):
    head = "participant,episode,step,p_apple,rt_ms,order,order_seed,started_at,answered_at,received_at,source\n"
    return head + "".join(",".join(map(str, r)) + "\n" for r in rows)


def test_import_checks_the_whole_file_before_storing_any_of_it(site, tmp_path, capsys):
    ep = ID["simple_pi_a"]
    good = [("p9", ep, t, 0.5, 900, 1, 4, "2026-01-01T10:00:00.000Z", "2026-01-01T10:00:01.000Z", "", "experiment")
            for t in range(3)]
    db = tmp_path / "db.sqlite"
    cases = [
        (good[:2] + [("p9", ep, 99, 0.5, 900, 1, 4, "", "", "", "experiment")], "line 4: step"),
        (good[:2] + [("p9", ep, 2, 1.7, 900, 1, 4, "", "", "", "experiment")], "line 4: p_apple"),
        (good[:2] + [("p9", "simple_pi_a", 2, 0.5, 900, 1, 4, "", "", "", "experiment")], "line 4: episode"),
        (good[:2] + [("p9", ep, 2, 0.5, 900, 1, 4, "", "", "", "synthetic")], "source = 'synthetic'"),
        (good[:2] + [("p9", ep, 2, "nan", 900, 1, 4, "", "", "", "experiment")], "a finite number"),
        (good[:2] + [("p9", ep, 2, 0.5, 900, 1, 4, "hello", "", "", "experiment")], "line 4: started_at"),
    ]
    for rows, words in cases:
        f = tmp_path / "page.csv"
        f.write_text(_page_csv(rows))
        assert main(["experiment", "import", str(f), "--db", str(db), "--site", str(site)]) == 2
        err = capsys.readouterr().err
        assert words in err and len(err.strip().splitlines()) == 1, (words, err)
    f = tmp_path / "page.csv"
    f.write_text(_page_csv(good))
    assert main(["experiment", "import", str(f), "--db", str(db), "--site", str(site)]) == 0
    clash = [good[0][:3] + (0.9,) + good[0][4:]]  # the same trial with another answer
    f.write_text(_page_csv(clash + [("p9", ep, 5, 0.5, 900, 1, 4, "", "", "", "experiment")]))
    assert main(["experiment", "import", str(f), "--db", str(db), "--site", str(site)]) == 2
    assert "another answer" in capsys.readouterr().err
    from ppl_publicself.study import TrialStore

    with TrialStore(db, readonly=True) as store:
        assert sorted(r["step"] for r in store.rows()) == [0, 1, 2]  # nothing of the bad files


def test_an_open_session_takes_writes_only_with_its_token(lab):
    """After the page's consent, no other page or script can add trials or events for that
    participant: without the token, or with another, a write gets 403 and stores nothing."""
    token = _post_event(lab.port, event(participant="alice", agreed=True))[1]["token"]
    for bad in (None, "x" * 24, token[:-1] + ("A" if token[-1] != "A" else "B")):
        status, body = _post_trial(lab.port, trial(participant="alice", step=1), bad)
        assert status == 403 and body["field"] == "X-Session-Token" and "nothing was stored" in body["error"]
        assert _post_event(lab.port, event(participant="alice", name="complete", answered=1), bad)[0] == 403
    assert lab.store.count() == 0
    assert _post_trial(lab.port, trial(participant="alice", step=1), token)[0] == 200
    assert post(lab.port, trial(participant="bob", step=1))[0] == 200  # no session opened: no token needed
    assert lab.store.count() == 2
