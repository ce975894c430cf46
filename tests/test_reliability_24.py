"""Issue 24, the rest: bad checkpoints in one line, fit's budget stated (and refused) before the
work, stale staging folders cleared, Ctrl-C after a command finished, a full disk under
``experiment serve --db`` a fault (exit 1) rather than bad input (exit 2)."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from ppl_publicself import WorldConfig, output, random_scenario, rollout
from ppl_publicself.cli import main
from ppl_publicself.paper.episodes import episodes_dir
from ppl_publicself.policies import BeliefActor, HeuristicLikelihood
from ppl_publicself.policies.likelihood import shipped_checkpoint

ROOT = Path(__file__).resolve().parents[1]


def one_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    lines = [ln for ln in err.splitlines() if "error" in ln or "interrupted" in ln]
    assert len(lines) == 1 and err.splitlines()[-1] == lines[0], err
    return lines[0]


# ---------------------------------------------------------------------- bad checkpoints
def _bad_checkpoints(tmp: Path) -> dict[str, tuple[Path, str]]:
    """name -> (file, words its one-line refusal holds)."""
    good = torch.load(shipped_checkpoint("pi_a"), weights_only=True)
    raw = Path(shipped_checkpoint("pi_a")).read_bytes()
    files = {"truncated": (raw[: len(raw) // 3], "truncated or damaged"),
             "random": (bytes(range(256)) * 20, "not a torch checkpoint of tensors"),
             "text": (b"not a checkpoint\n", "not a ")}
    out = {}
    for name, (data, words) in files.items():
        (tmp / f"{name}.pt").write_bytes(data)
        out[name] = (tmp / f"{name}.pt", words)
    edits = {"no_hidden": (lambda d: d.pop("hidden"), "hidden = None"),
             "obs_text": (lambda d: d.__setitem__("obs_dim", "abc"), "obs_dim = 'abc'"),
             "huge": (lambda d: d.__setitem__("hidden", [60000, 60000]), "weights with 1024 inputs; at most"),
             "frames": (lambda d: d.__setitem__("frame_stack", -3), "frame_stack = -3"),
             "weights": (lambda d: d.__setitem__("state_dict", {"x": torch.zeros(2)}), "weights do not fit"),
             "foreign": (lambda d: d.clear(), "format = None: not a 'ppl-publicself-policy' checkpoint")}
    for name, (edit, words) in edits.items():
        d = dict(good)
        edit(d)
        torch.save(d, tmp / f"{name}.pt")
        out[name] = (tmp / f"{name}.pt", words)
    return out


def test_a_bad_checkpoint_is_one_line_naming_the_file_without_torchs_text(tmp_path, capsys):
    """Issue 24: torch's paragraph came embedded (4 lines on a terminal); hand-edited headers were tracebacks."""
    ep = tmp_path / "ep.json"
    for name, (path, words) in _bad_checkpoints(tmp_path).items():
        for argv in (["simulate", "--policy", str(path), "--seed", "1", "--out", str(ep)],
                     ["evaluate", str(path), "--episodes", "1"]):
            assert main(argv) == 2, (name, argv)
            err = one_line(capsys)
            assert f"{path}: " in err and words in err, (name, err)
            assert "PytorchStreamReader" not in err and "weights_only` argument" not in err and len(err) < 400, err
    assert not ep.exists()


def test_a_checkpoint_of_the_other_role_says_which_flag_takes_it(tmp_path, capsys):
    episode = str(episodes_dir() / "simple_pi_a.json")
    rc = main(["infer", episode, "--likelihood", str(shipped_checkpoint("pi_a")), "--out", str(tmp_path / "p.csv")])
    assert rc == 2
    err = one_line(capsys)
    assert "pi_a.pt: role = 'actor': an actor policy on image strips: use it with --policy" in err, err
    assert "here a 'meta' checkpoint is needed" in err


# ---------------------------------------------------------------------- fit's budget
def test_fit_refuses_an_episode_over_the_budget_before_any_evaluation(capsys, monkeypatch):
    """Issue 24: a shipped full-world episode: refused with the estimate, before the optimiser starts."""
    calls = []
    monkeypatch.setattr(torch.optim.LBFGS, "step", lambda self, closure: calls.append(1))
    t0 = time.perf_counter()
    assert main(["fit", str(episodes_dir() / "simple_pi_a.json")]) == 2
    err = one_line(capsys)
    assert "about 6.52e+08 elements" in err and "max_elements" in err, err
    assert not calls and time.perf_counter() - t0 < 60


def test_fit_states_its_budget_and_shows_a_bar_over_the_evaluations(tmp_path, capsys, monkeypatch):
    cfg = WorldConfig.small()
    ep = rollout(BeliefActor(HeuristicLikelihood(4.0), "apple", cfg), random_scenario(0, cfg), cfg, target="apple", seed=0)
    path = tmp_path / "e.json"
    ep.save(path)
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)  # the bar is drawn on a terminal only
    rc = main(["fit", str(path), "--model", "privateself", "--belief", "deterministic", "--max-iter", "4",
               "--grid", "1", "3", "2"])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    assert "fit: budget at most 5 evaluations of the exact likelihood, each enumerating about" in cap.out
    assert "profile rationality: budget at most 2 points" in cap.out
    assert "evaluation/s" in cap.err or "s/evaluation" in cap.err  # the tqdm bar
    assert "rationality = " in cap.out
    assert main(["fit", str(path), "--max-iter", "0"]) == 2
    assert "--max-iter" in one_line(capsys)


# ---------------------------------------------------------------------- stale staging
def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_stale_staging_folders_of_a_killed_writer_are_removed_by_the_next_run(tmp_path):
    """Issue 24: SIGKILL left .NAME.*.partial folders that no later run cleared."""
    dest = tmp_path / "result"
    dead = _dead_pid()
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        stale = tmp_path / f".result.{dead}-abc123.partial"
        in_use = tmp_path / f".result.{live.pid}-def456.partial"
        other = tmp_path / f".other.{dead}-abc123.partial"
        legacy = tmp_path / ".result.k2j3h4.partial"  # written before the pid was in the name: left alone
        longer = tmp_path / f".result.{dead}-x.{dead}-ab.partial"  # of the output "result.{dead}-x": not ours
        for d in (stale, in_use, other, legacy, longer):
            d.mkdir()
            (d / "report.md").write_text("half\n")
        stale_file = tmp_path / f".result.json.{dead}-x1.tmp.json"
        stale_file.write_text("{")
        with output.output_folder(dest, known={"report.md"}) as stage:
            assert stage.name.startswith(f".result.{os.getpid()}-") and stage.name.endswith(".partial")
            output.write_text(stage / "report.md", "whole\n")
        assert not stale.exists() and in_use.exists() and other.exists() and legacy.exists() and longer.exists()
        assert (dest / "report.md").read_text() == "whole\n"
        output.write_json(tmp_path / "result.json", {"a": 1})
        assert not stale_file.exists()
    finally:
        live.kill()
        live.wait()


def test_an_earlier_result_set_aside_by_a_killed_swap_comes_back(tmp_path):
    """Killed between "old aside" and "new in": the next run restores the earlier result first."""
    dest = tmp_path / "result"
    aside = tmp_path / f".result.{_dead_pid()}-q9.old"
    (aside / "result").mkdir(parents=True)
    (aside / "result" / "report.md").write_text("earlier\n")
    with pytest.raises(RuntimeError):
        with output.output_folder(dest, known={"report.md"}):
            assert (dest / "report.md").read_text() == "earlier\n"
            raise RuntimeError("this run fails too")
    assert (dest / "report.md").read_text() == "earlier\n" and not aside.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result"]


# ---------------------------------------------------------------------- Ctrl-C after "wrote ..."
def test_sigint_after_the_command_finished_is_one_line_or_nothing_never_a_traceback(tmp_path):
    """Issue 24: a SIGINT landing after "wrote ..." killed the process with no line (or torch's exit
    handler printed a KeyboardInterrupt traceback)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    seen = set()
    for delay in (0.0, 0.0005, 0.002, 0.01, 0.05):
        out = tmp_path / f"ep{delay}.json"
        p = subprocess.Popen([sys.executable, "-m", "ppl_publicself.cli", "simulate", "--seed", "1", "--policy",
                              "random", "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, env=env)
        assert p.stdout.readline().startswith("wrote ")
        time.sleep(delay)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=60)
        assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
        assert p.returncode in (0, 130), (delay, p.returncode, err)
        if p.returncode == 130:  # one line; which one depends on where the signal lands
            lines = err.strip().splitlines()
            assert lines and lines[-1] in ("publicself simulate: interrupted after it had finished (its output is "
                                           "complete)", "publicself simulate: interrupted (no output file was left "
                                           "half-written)"), err
        assert out.is_file()
        seen.add(p.returncode)
    assert 130 in seen or seen == {0}


# ---------------------------------------------------------------------- a full disk under serve --db
def test_a_full_disk_under_serve_db_is_a_fault_exit_1_not_bad_input(tmp_path, capsys, monkeypatch):
    """Issue 24: SQLite's "database or disk is full" was reported as "not a study database", exit 2."""
    from ppl_publicself.study import build_site

    site = tmp_path / "site"
    build_site(site)
    real = sqlite3.connect

    def full_disk(*args, **kwargs):  # a disk with room for one page: SQLITE_FULL on the first table
        db = real(*args, **kwargs)
        db.execute("PRAGMA max_page_count = 1")
        return db

    monkeypatch.setattr(sqlite3, "connect", full_disk)
    db = tmp_path / "study.sqlite"
    assert main(["experiment", "serve", str(site), "--db", str(db), "--port", "0"]) == 1
    err = one_line(capsys)
    assert err.startswith(f"publicself experiment serve: error: {db}: the study database cannot be written"), err
    assert "full" in err and "not a study database" not in err
    monkeypatch.setattr(sqlite3, "connect", real)
    (tmp_path / "junk.sqlite").write_bytes(b"x" * 4096)  # bad input stays exit 2
    assert main(["experiment", "serve", str(site), "--db", str(tmp_path / "junk.sqlite"), "--port", "0"]) == 2
    assert "not a study database" in one_line(capsys)
