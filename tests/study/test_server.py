"""The lab server under bad input, under load, and killed mid-run (all on 127.0.0.1, bounded)."""

from __future__ import annotations

import http.client
import json
import re
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from _lab import ID, post, request, trial

from ppl_publicself.study import TrialStore
from ppl_publicself.study.server import MAX_BODY


def _rows(lab, practice=False):
    return lab.store.rows(practice=practice)


def test_health_and_static_files(lab):
    status, body = request(lab.port, "GET", "/api/health")
    assert status == 200 and body["ok"] is True and body["service"] == "publicself-lab"
    assert body["episodes"] == sorted(ID.values()) and body["n_trials"] == 0
    assert request(lab.port, "GET", "/index.html")[0] == 200
    assert request(lab.port, "GET", "/manifest.json")[1]["format"] == "ppl-publicself-experiment"
    assert request(lab.port, "GET", "/api/nothing")[0] == 404
    assert request(lab.port, "GET", "/../../etc/passwd")[0] == 404
    assert lab.url.startswith("http://127.0.0.1:")


def test_one_trial_and_a_list_are_stored(lab):
    status, body = post(lab.port, trial(step=0, p_apple=0.61, order=3, order_seed=7,
                                        started_at="2026-01-01T10:00:00.000Z", answered_at="2026-01-01T10:00:01.234Z"))
    assert (status, body["stored"], body["repeats"]) == (200, 1, 0)
    status, body = post(lab.port, [trial(step=1), trial(step=2), trial(participant="p2", step=0)])
    assert (status, body["stored"]) == (200, 3)
    rows = _rows(lab)
    assert len(rows) == 4
    first = next(r for r in rows if r["participant"] == "p1" and r["step"] == 0)
    assert first["p_apple"] == 0.61 and first["order"] == 3 and first["order_seed"] == 7
    assert first["started_at"] == "2026-01-01T10:00:00.000Z" and first["received_at"]


BAD = [  # (name, body, status, words in the message)
    ("malformed JSON", '{"participant": "p1", "episode": ', 400, ["not valid JSON"]),
    ("NaN", '{"participant": "p1", "episode": "%s", "step": 0, "p_apple": NaN, "rt_ms": 1}' % ID["simple_pi_a"], 400,
     ["NaN"]),
    ("not an object", json.dumps("hello"), 400, ["JSON object"]),
    ("empty list", "[]", 400, ["empty list"]),
    ("missing field", json.dumps({"participant": "p1", "episode": ID["simple_pi_a"], "step": 0, "rt_ms": 1}), 400,
     ["p_apple", "missing"]),
    ("unknown field", json.dumps(trial(colour="red")), 400, ["colour", "not a field"]),
    ("step as text", json.dumps(trial(step="3")), 400, ["step", "'3'", "whole number"]),
    ("step as float", json.dumps(trial(step=1.0)), 400, ["step", "whole number"]),
    ("step as bool", json.dumps(trial(step=True)), 400, ["step", "whole number"]),
    ("p_apple as text", json.dumps(trial(p_apple="0.5")), 400, ["p_apple", "number"]),
    ("participant as number", json.dumps(trial(participant=17)), 400, ["participant", "text"]),
    ("empty participant", json.dumps(trial(participant="")), 400, ["participant", "1 to 128"]),
    ("slider above 100", json.dumps(trial(p_apple=1.37)), 400, ["p_apple", "1.37", "0 to 1"]),
    ("slider as 0-100", json.dumps(trial(p_apple=73)), 400, ["p_apple", "73", "divided by 100"]),
    ("slider below 0", json.dumps(trial(p_apple=-0.01)), 400, ["p_apple", "-0.01"]),
    ("negative rt", json.dumps(trial(rt_ms=-5)), 400, ["rt_ms"]),
    ("unknown episode", json.dumps(trial(episode="simple_pi_z")), 400, ["episode", "simple_pi_z", ID["simple_pi_a"]]),
    ("step past the end", json.dumps(trial(step=11)), 400, ["step", "11", "0 to 10"]),
    ("negative step", json.dumps(trial(step=-1)), 400, ["step", "-1"]),
    ("practice episode as data", json.dumps(trial(episode="practice")), 400, ["episode", "practice"]),
    ("bad order", json.dumps(trial(order=0)), 400, ["order"]),
    ("bad practice flag", json.dumps(trial(practice="yes")), 400, ["practice"]),
    ("one bad trial in a list", json.dumps([trial(step=0), trial(step=1), trial(step=99)]), 400, ["[2].step", "99"]),
    ("the same trial twice in a list", json.dumps([trial(step=4), trial(step=4)]), 400, ["[1]", "twice"]),
    ("whitespace participant", json.dumps(trial(participant="   ")), 400, ["participant", "space"]),
    ("participant with a trailing space", json.dumps(trial(participant="p1 ")), 400, ["participant", "space"]),
    ("started_at not a time", json.dumps(trial(started_at="hello")), 400, ["started_at", "hello", "ISO 8601"]),
    ("answered_at without a zone", json.dumps(trial(answered_at="2026-01-01T10:00:00")), 400, ["answered_at", "zone"]),
    ("started_at a date only", json.dumps(trial(started_at="2026-01-01+00:00")), 400, ["started_at"]),
    ("started_at empty", json.dumps(trial(started_at="")), 400, ["started_at"]),
]


@pytest.mark.parametrize("name, body, status, words", BAD, ids=[b[0] for b in BAD])
def test_bad_input_is_refused_and_stores_nothing(lab, name, body, status, words):
    assert post(lab.port, trial(participant="before", step=5))[0] == 200
    before = _rows(lab), _rows(lab, practice=True)
    got, answer = request(lab.port, "POST", "/api/trials", body, {"Content-Type": "application/json"})
    assert got == status, answer
    assert answer["error"] and answer["field"]
    for w in words:
        assert w in answer["error"], (w, answer)
    assert (_rows(lab), _rows(lab, practice=True)) == before  # the database is unchanged


def test_a_write_from_another_site_is_refused_and_stores_nothing(lab):
    body = json.dumps(trial(participant="forged"))
    for origin in ("http://evil.example", "null", f"http://127.0.0.1:{lab.port}.evil.example"):
        got, answer = request(lab.port, "POST", "/api/trials", body, {"Content-Type": "text/plain", "Origin": origin})
        assert got == 403 and answer["field"] == "Origin" and "own pages" in answer["error"], answer
    assert _rows(lab) == []
    own = {"Content-Type": "application/json", "Origin": f"http://127.0.0.1:{lab.port}"}
    assert request(lab.port, "POST", "/api/trials", body, own)[0] == 200  # the page's own origin
    assert [r["participant"] for r in _rows(lab)] == ["forged"]


def test_a_short_body_is_dropped_after_the_timeout_and_stores_nothing(site, tmp_path):
    import socket

    from ppl_publicself.study import LabServer

    with LabServer(site, tmp_path / "db.sqlite", port=0, request_timeout=0.5).start() as lab:
        with socket.create_connection(("127.0.0.1", lab.port), timeout=10) as s:
            s.sendall(b"POST /api/trials HTTP/1.1\r\nHost: x\r\nContent-Length: 100\r\n\r\n" + b'{"particip')
            t0 = time.monotonic()
            assert s.recv(100) == b""  # closed by the server, not held
            assert time.monotonic() - t0 < 5.0
        assert request(lab.port, "GET", "/api/health")[1]["n_trials"] == 0


def test_body_over_the_limit_gets_413_and_stores_nothing(lab):
    big = json.dumps([trial(step=0, participant="x" * 100)] * 1) + " " * (MAX_BODY + 10)
    status, answer = request(lab.port, "POST", "/api/trials", big, {"Content-Type": "application/json"})
    assert status == 413 and "at most 1,000,000 bytes" in answer["error"]
    assert _rows(lab) == []
    # a Content-Length claiming more than the limit is refused without reading the body
    status, answer = request(lab.port, "POST", "/api/trials", b"{}", {"Content-Length": str(10**9)})
    assert status == 413 and _rows(lab) == []


def test_not_utf8_wrong_path_and_no_length(lab):
    assert request(lab.port, "POST", "/api/trials", b"\xff\xfe{}")[0] == 415
    assert request(lab.port, "POST", "/api/other", json.dumps(trial()))[0] == 404
    assert request(lab.port, "GET", "/api/trials")[0] == 404
    assert _rows(lab) == []


def test_repeat_is_an_idempotent_200_and_a_changed_repeat_a_409(lab):
    t = trial(step=3, p_apple=0.8, rt_ms=900)
    assert post(lab.port, t) == (200, {"ok": True, "stored": 1, "repeats": 0})
    before = _rows(lab)
    assert post(lab.port, t) == (200, {"ok": True, "stored": 0, "repeats": 1})
    assert post(lab.port, [t, trial(step=4)])[1]["stored"] == 1
    assert len(_rows(lab)) == 2 and _rows(lab)[0] == before[0]
    before = _rows(lab)
    status, answer = post(lab.port, [trial(step=5), {**t, "p_apple": 0.2}])  # all or nothing
    assert status == 409 and "already stored with another answer" in answer["error"] and "[1]" in answer["error"]
    assert _rows(lab) == before


def test_practice_trials_are_kept_apart(lab):
    assert post(lab.port, trial(episode="practice", step=0, practice=True))[0] == 200
    assert post(lab.port, trial(episode=ID["simple_pi_a"], step=0, practice=False))[0] == 200
    assert post(lab.port, trial(episode=ID["simple_pi_a"], step=0, practice=True))[0] == 400  # not a practice episode
    assert [r["episode"] for r in _rows(lab, practice=True)] == ["practice"]
    assert [r["episode"] for r in _rows(lab)] == [ID["simple_pi_a"]]


def test_twenty_participants_at_once(lab, site):
    """20 threads, each a participant posting every trial of the six episodes one request at a
    time (some twice): every trial stored exactly once."""
    manifest = json.loads((site / "manifest.json").read_text())
    plan = [(e["name"], t) for e in manifest["episodes"] for t in range(e["n_steps"])]
    errors, statuses = [], []
    deadline = time.monotonic() + 120
    start = threading.Barrier(20, timeout=30)

    def participant(k):
        try:
            start.wait()
            for i, (ep, t) in enumerate(plan):
                if time.monotonic() > deadline:
                    raise TimeoutError("participant %d ran out of time" % k)
                body = trial(participant=f"sim{k:02d}", episode=ep, step=t, p_apple=((k * 7 + i) % 101) / 100,
                             rt_ms=100 + i)
                for _ in range(2 if i % 10 == 0 else 1):  # some repeats, as a flaky network would send
                    statuses.append(post(lab.port, body)[0])
        except Exception as e:  # reported below
            errors.append(repr(e))

    threads = [threading.Thread(target=participant, args=(k,)) for k in range(20)]
    for th in threads:
        th.start()
    for th in threads:
        th.join(150)
    assert not errors and not any(th.is_alive() for th in threads)
    assert set(statuses) == {200}
    rows = _rows(lab)
    assert len(rows) == 20 * len(plan)
    keys = {(r["participant"], r["episode"], r["step"]) for r in rows}
    assert keys == {(f"sim{k:02d}", ep, t) for k in range(20) for ep, t in plan}
    for r in rows:
        k = int(r["participant"][3:])
        i = plan.index((r["episode"], r["step"]))
        assert r["p_apple"] == ((k * 7 + i) % 101) / 100


def _start_server(site, db):
    """``publicself experiment serve SITE --db DB --port 0`` as a subprocess; ``(process, port)``."""
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    # SIGINT as at a terminal: a shell that starts a job in the background (as CI may) leaves it ignored
    proc = subprocess.Popen([sys.executable, "-m", "ppl_publicself.cli", "experiment", "serve", str(site), "--db",
                             str(db), "--port", "0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    line = proc.stdout.readline()  # "serving SITE at http://127.0.0.1:PORT/ ..."
    if "http://127.0.0.1:" not in line:
        proc.kill()
        raise AssertionError(f"no URL printed: {line!r} {proc.stderr.read()}")
    return proc, int(line.split("http://127.0.0.1:")[1].split("/")[0])


def test_sigkill_mid_run_loses_no_acknowledged_trial(site, tmp_path):
    """A participant posts as fast as it can; the server is killed with SIGKILL in the middle and
    restarted on the same database: every trial that got a 200 is there, and posting goes on."""
    db = tmp_path / "study.sqlite"
    manifest = json.loads((site / "manifest.json").read_text())
    plan = [(e["name"], t) for e in manifest["episodes"] for t in range(e["n_steps"])]
    proc, port = _start_server(site, db)
    acked, stop = [], threading.Event()

    def participant():
        for i in range(10_000):  # bounded; stops at the kill
            if stop.is_set():
                return
            ep, t = plan[i % len(plan)]
            body = trial(participant=f"k{i // len(plan)}", episode=ep, step=t, p_apple=0.5, rt_ms=float(i))
            try:
                if post(port, body)[0] == 200:
                    acked.append((body["participant"], ep, t))
            except (OSError, http.client.HTTPException):
                return  # the server is gone (a response cut off by the kill is no acknowledgement)

    th = threading.Thread(target=participant)
    try:
        th.start()
        t0 = time.monotonic()
        while len(acked) < 40 and time.monotonic() - t0 < 60:
            time.sleep(0.01)
        assert len(acked) >= 40
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
        stop.set()
        th.join(30)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.stdout.close()
        proc.stderr.close()
    proc2, port2 = _start_server(site, db)
    try:
        status, health = request(port2, "GET", "/api/health")
        assert status == 200 and health["n_trials"] >= len(acked)
        with TrialStore(db, readonly=True) as store:
            stored = {(r["participant"], r["episode"], r["step"]) for r in store.rows()}
        assert set(acked) <= stored
        assert post(port2, trial(participant="after", step=0))[0] == 200  # serving again
    finally:
        proc2.send_signal(signal.SIGINT)
        try:
            out, err = proc2.communicate(timeout=60)  # generous: the machine may be busy
        except subprocess.TimeoutExpired:
            proc2.kill()
            out, err = proc2.communicate()
    assert "stopped" in out, f"no clean stop after SIGINT; stdout {out!r}, stderr {err[-2000:]!r}"


# ---------------------------------------------------------------------- issue 24: malformed manifests, raw garbage, odd databases
def _fake_site(tmp_path, manifest_text: str):
    from ppl_publicself.study.stimuli import MANIFEST_FORMAT, MANIFEST_VERSION

    site = tmp_path / "site"
    site.mkdir()
    head = f'{{"format": "{MANIFEST_FORMAT}", "version": {MANIFEST_VERSION}'
    (site / "manifest.json").write_text(head + manifest_text + "}")
    return site


def _deep(n):
    return "[" * n + "]" * n


BAD_MANIFESTS = [
    ("", "episodes = None"),
    (', "episodes": "simple_pi_a"', "episodes = 'simple_pi_a'"),
    (', "episodes": {"simple_pi_a": 11}', "episodes = {"),
    (', "episodes": []', "episodes = []"),
    (', "episodes": [1]', "episodes[0] = 1"),
    (', "episodes": [{"n_steps": 3}]', "episodes[0].name = None"),
    (', "episodes": [{"name": "a", "n_steps": "many"}]', "episodes[0].n_steps = 'many'"),
    (', "episodes": [{"name": "a", "n_steps": NaN}]', "NaN and Infinity are not numbers here"),
    (', "episodes": [{"name": "a", "n_steps": 1e999}]', "too large for a float"),
    (', "episodes": [{"name": "a", "n_steps": 2.5}]', "episodes[0].n_steps = 2.5"),
    (', "episodes": [{"name": "a", "n_steps": true}]', "episodes[0].n_steps = True"),
    (', "episodes": [{"name": "a", "n_steps": -3}]', "episodes[0].n_steps = -3"),
    (', "episodes": [{"name": "a", "n_steps": 3}, {"name": "a", "n_steps": 4}]', "each episode once"),
    (', "episodes": [{"name": "a", "n_steps": 3}], "practice": [1]', "practice = [1]"),
    (', "episodes": [{"name": "a", "n_steps": 3}], "practice": {"name": "p", "n_steps": "x"}', "practice.n_steps"),
    (', "episodes": ' + _deep(100_000), "nested too deeply"),
]


@pytest.mark.parametrize("text, words", BAD_MANIFESTS, ids=[w for _, w in BAD_MANIFESTS])
def test_serve_refuses_a_malformed_manifest_in_one_line(tmp_path, capsys, text, words):
    from ppl_publicself.cli import main

    site = _fake_site(tmp_path, text)
    rc = main(["experiment", "serve", str(site), "--db", str(tmp_path / "db.sqlite"), "--port", "0"])
    err = capsys.readouterr().err
    assert rc == 2 and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert words in err, (words, err)


@pytest.mark.parametrize("raw", [b"\x00\x01garbage\r\n\r\n", b"GET\r\n\r\n", b"NOT A REQUEST LINE AT ALL\r\n\r\n",
                                 b"GET / HTTP/9.9\r\n\r\n", b"\xff\xfe\r\n\r\n", b"GET /" + b"a" * 70_000 + b" HTTP/1.1\r\n\r\n",
                                 b"GET / HTTP/1.1\r\n" + b"X: y\r\n" * 200 + b"\r\n"])
def test_a_garbage_request_line_gets_an_answer_and_no_server_side_traceback(lab, capfd, raw):
    import socket

    with socket.create_connection(("127.0.0.1", lab.port), timeout=10) as s:
        s.sendall(raw)
        s.shutdown(socket.SHUT_WR)
        answer = b""
        while chunk := s.recv(65536):
            answer += chunk
    status = answer.split(b"\r\n", 1)[0]  # an HTTP/0.9-style line gets the error page without a status line
    assert (status.startswith(b"HTTP/") and status[9:10] in (b"4", b"5")) or re.search(rb"Error code: [45]", answer), answer[:200]
    assert request(lab.port, "GET", "/api/health")[0] == 200
    time.sleep(0.1)  # the handler thread's last words
    err = capfd.readouterr().err
    assert "Traceback" not in err and "AttributeError" not in err, err


def _export(tmp_path, capsys, db, *extra):
    from ppl_publicself.cli import main

    out = tmp_path / "out.csv"
    rc = main(["experiment", "export", "--db", str(db), "--out", str(out), *extra])
    return rc, capsys.readouterr().err, out


def test_export_of_a_database_with_a_foreign_trials_table_is_one_line(tmp_path, capsys):
    import sqlite3

    db = tmp_path / "foreign.sqlite"
    with sqlite3.connect(db) as c:
        c.execute("CREATE TABLE trials (x TEXT)")
        c.execute("INSERT INTO trials VALUES ('hello')")
    c.close()
    rc, err, out = _export(tmp_path, capsys, db)
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "'trials' is not a study table" in err, err
    assert not out.exists()


def test_export_without_a_practice_table(tmp_path, capsys):
    import sqlite3

    db = tmp_path / "study.sqlite"
    with TrialStore(db) as store:
        store.add(validate_one(trial()))
    with sqlite3.connect(db) as c:
        c.execute("DROP TABLE practice_trials")
    c.close()
    rc, err, out = _export(tmp_path, capsys, db)
    assert rc == 0 and out.read_text().count("\n") == 2, err  # the data are still there
    rc, err, _ = _export(tmp_path, capsys, db, "--practice")
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "'practice_trials'" in err, err


def validate_one(t):
    from ppl_publicself.study.store import validate_trials

    return validate_trials(t, {ID["simple_pi_a"]: 11}, {})


TAMPERED = [("p_apple", 7.5, "p_apple"), ("p_apple", -0.1, "p_apple"), ("rt_ms", -5, "rt_ms"),
            ("step", -1, "step"), ("step", "'two'", "step"), ("p_apple", "'high'", "p_apple"),
            ("participant", "''", "participant")]


@pytest.mark.parametrize("column, value, words", TAMPERED, ids=[f"{c}={v}" for c, v, _ in TAMPERED])
def test_export_refuses_a_tampered_database(tmp_path, capsys, column, value, words):
    """Issue 24: a database changed outside the server (CHECKs off) exported p_apple 7.5."""
    import sqlite3

    db = tmp_path / "study.sqlite"
    with TrialStore(db) as store:
        store.add(validate_one([trial(step=0), trial(step=1)]))
    c = sqlite3.connect(db)
    c.execute("PRAGMA ignore_check_constraints = ON")
    c.execute(f'UPDATE trials SET "{column}" = {value} WHERE step = 1 OR "{column}" = 1')
    c.commit()
    c.close()
    rc, err, out = _export(tmp_path, capsys, db)
    assert rc == 2 and len(err.strip().splitlines()) == 1 and words in err and "changed outside" in err, err
    assert not out.exists()


def test_fuzz_tampered_databases_export_checked_rows_or_one_line(tmp_path, capsys):
    """60 generated tamperings: the export holds only rows compare can trust, or exits 2 in one line."""
    import csv
    import io
    import random
    import sqlite3

    rng = random.Random(24)
    values = ["7.5", "-1", "0.5", "1e308", "'x'", "NULL", "''", "3", "0", "'1'", "X'00'", "-0.0", "86400001"]
    columns = ["p_apple", "rt_ms", "step", "participant", "episode", "\"order\"", "order_seed", "received_at"]
    for i in range(60):
        db = tmp_path / f"s{i}.sqlite"
        with TrialStore(db) as store:
            store.add(validate_one([trial(step=0), trial(step=1)]))
        c = sqlite3.connect(db)
        c.execute("PRAGMA ignore_check_constraints = ON")
        try:
            c.execute(f"UPDATE trials SET {rng.choice(columns)} = {rng.choice(values)} WHERE step = 1")
        except sqlite3.DatabaseError:  # NOT NULL and the like: that tampering is impossible
            pass
        c.commit()
        c.close()
        out = tmp_path / f"o{i}.csv"
        from ppl_publicself.cli import main

        rc = main(["experiment", "export", "--db", str(db), "--out", str(out)])
        err = capsys.readouterr().err
        if rc == 0:
            rows = list(csv.DictReader(io.StringIO(out.read_text())))
            assert all(0 <= float(r["p_apple"]) <= 1 and float(r["rt_ms"]) >= 0 and int(r["step"]) >= 0 for r in rows)
        else:
            assert rc == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
            assert not out.exists()


def test_shutdown_ends_kept_alive_connections(site, tmp_path):
    """A browser's kept-alive connection must not outlive the server: its handler would go on
    answering on the closed database (500s) while a restarted server waits on the same port."""
    import socket

    from ppl_publicself.study import LabServer

    lab = LabServer(site, tmp_path / "db.sqlite", port=0).start()
    with socket.create_connection(("127.0.0.1", lab.port), timeout=10) as s:
        s.sendall(b"GET /api/health HTTP/1.1\r\nHost: x\r\n\r\n")
        answer = b""
        while b"\r\n\r\n" not in answer:
            answer += s.recv(65536)
        head, body = answer.split(b"\r\n\r\n", 1)
        length = int(re.search(rb"Content-Length: (\d+)", head).group(1))
        while len(body) < length:
            body += s.recv(65536)
        assert head.startswith(b"HTTP/1.1 200") and b'"ok": true' in body  # the whole answer; kept alive
        lab.shutdown()
        t0 = time.monotonic()
        s.settimeout(5)
        try:
            rest = s.recv(65536)
        except ConnectionResetError:
            rest = b""
        assert rest == b"" and time.monotonic() - t0 < 2.0  # closed by the server, not left open


def test_behind_a_proxy_that_keeps_the_prefix_the_study_is_served_under_it(site, tmp_path, capsys):
    from ppl_publicself.cli import main
    from ppl_publicself.study import LabServer

    with LabServer(site, tmp_path / "db.sqlite", port=0, base_path="/robot-study").start() as lab:
        assert lab.url.endswith("/robot-study/")
        assert request(lab.port, "GET", "/robot-study/api/health")[1]["ok"] is True
        assert request(lab.port, "GET", "/robot-study/index.html")[0] == 200
        assert request(lab.port, "GET", "/robot-study/manifest.json")[0] == 200
        status, body = request(lab.port, "POST", "/robot-study/api/trials", json.dumps(trial()),
                               {"Content-Type": "application/json"})
        assert status == 200 and body["stored"] == 1
        assert request(lab.port, "GET", "/index.html")[0] == 404  # outside the prefix: nothing
        assert request(lab.port, "GET", "/api/health")[0] == 404
    for bad in ("robot", "/robot/", "/a b", "/../x"):
        assert main(["experiment", "serve", str(site), "--db", str(tmp_path / "d.sqlite"), "--port", "0",
                     "--base-path", bad]) == 2
        assert "--base-path" in capsys.readouterr().err
