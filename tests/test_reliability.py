"""Reliability at the package's boundary: the output writer, the CLI's top-level handler, and
validation of command-line arguments, JSON files and posterior CSVs (issue 13), and the Python
API's parameters (numbers, likelihood outputs, errors raised inside Pyro traces).

Each category is tested by several members, not only the issue's examples: special files as
outputs, concurrent writers, interrupted folder writes, bad arguments, bad files, and a seeded fuzz.
"""

import errno
import hashlib
import json
import math
import os
import pickle
import random
import re
import signal
import socket
import stat
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import torch

import ppl_publicself
from ppl_publicself import output
from ppl_publicself.cli import main
from ppl_publicself.errors import InputError
from ppl_publicself.paper.episodes import episodes_dir

REPO = Path(ppl_publicself.__file__).resolve().parent.parent
EPISODE = episodes_dir() / "simple_pi_a.json"  # 11 steps: quick to load and replay


# ---------------------------------------------------------------------- helpers
def _hashes(folder: Path) -> dict[str, str]:
    """sha256 of every file under ``folder``, by relative path (folders listed with an empty hash)."""
    out = {}
    for p in sorted(folder.rglob("*")):
        out[str(p.relative_to(folder))] = hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else ""
    return out


def _run_cli(capsys, argv):
    """``main(argv)`` in-process: (exit code, stderr). Any exception but SystemExit fails the test."""
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as e:  # argparse's --help/--version only
        rc = e.code
    return rc, capsys.readouterr().err


def _assert_one_line_refusal(rc, err, *words, code=2):
    assert rc == code, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    for w in words:
        assert w in err, (w, err)


def _subprocess_env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _make_socket(path: Path) -> bool:
    """Bind a UNIX socket at ``path`` (False where the path is too long for a socket address)."""
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        s.bind(str(path))
    except OSError:
        return False
    finally:
        s.close()
    return True


# ---------------------------------------------------------------------- special files as outputs
def test_out_onto_a_fifo_is_refused_and_the_fifo_stays_a_fifo(tmp_path, capsys):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(InputError, match="FIFO"):
        output.check_writable(fifo, "--out")
    with pytest.raises(InputError):
        output.write_text(fifo, "x")  # would block or replace the FIFO; refused before opening it
    gif_fifo = tmp_path / "pipe.gif"
    os.mkfifo(gif_fifo)
    for argv in (["scenario", "--seed", "1", "--out", fifo],
                 ["simulate", "--seed", "1", "--max-steps", "3", "--out", fifo],
                 ["render", EPISODE, "--out", gif_fifo]):
        rc, err = _run_cli(capsys, argv)
        _assert_one_line_refusal(rc, err, "--out", "FIFO")
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode) and stat.S_ISFIFO(os.lstat(gif_fifo).st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pipe", "pipe.gif"]  # no temporary files left


@pytest.mark.parametrize("target_kind", ["file", "folder", "dangling"])
def test_out_onto_a_symlink_is_refused_and_its_target_is_untouched(tmp_path, capsys, target_kind):
    target = tmp_path / "target"
    if target_kind == "file":
        target.write_text("original")
    elif target_kind == "folder":
        target.mkdir()
    link = tmp_path / "link.json"
    link.symlink_to(target)
    rc, err = _run_cli(capsys, ["scenario", "--seed", "1", "--out", link])
    _assert_one_line_refusal(rc, err, "--out", "symbolic link")
    assert link.is_symlink() and os.readlink(link) == str(target)
    if target_kind == "file":
        assert target.read_text() == "original"
    assert not (target_kind == "dangling" and target.exists())


def test_out_onto_a_socket_or_a_folder_is_refused(tmp_path, capsys):
    sock = tmp_path / "s"
    if _make_socket(sock):
        rc, err = _run_cli(capsys, ["scenario", "--seed", "1", "--out", sock])
        _assert_one_line_refusal(rc, err, "--out", "socket")
        assert stat.S_ISSOCK(os.lstat(sock).st_mode)
    rc, err = _run_cli(capsys, ["scenario", "--seed", "1", "--out", tmp_path])
    _assert_one_line_refusal(rc, err, "--out", "is a folder")


def test_parent_that_is_a_file_and_missing_parents(tmp_path, capsys):
    (tmp_path / "plain").write_text("x")
    rc, err = _run_cli(capsys, ["scenario", "--seed", "1", "--out", tmp_path / "plain" / "deeper" / "s.json"])
    _assert_one_line_refusal(rc, err, "--out", "is a file, not a folder")
    rc, _ = _run_cli(capsys, ["scenario", "--seed", "1", "--out", tmp_path / "new" / "deeper" / "s.json"])
    assert rc == 0 and (tmp_path / "new" / "deeper" / "s.json").is_file()


def test_read_only_folder_is_refused_before_any_work(tmp_path, capsys, monkeypatch):
    # tests may run as root, for whom chmod 0o555 does not bind; stand in for a read-only folder
    ro = tmp_path / "ro"
    ro.mkdir()
    real_access = os.access
    monkeypatch.setattr(output.os, "access", lambda p, mode: False if Path(p) == ro else real_access(p, mode))
    for argv in (["scenario", "--seed", "1", "--out", ro / "s.json"],
                 ["train", "meta", "--steps", "10", "--out", ro / "m.pt"],
                 ["infer", EPISODE, "--out", ro / "p.csv"],
                 ["plot", tmp_path / "missing.csv", "--out", ro / "p.png"],
                 ["render", EPISODE, "--out", ro / "e.gif"],
                 ["study", "--out", ro / "study"],
                 ["reproduce", "--out", ro / "repro"],
                 ["episodes", "--search", "--out", ro / "eps"]):
        t0 = time.perf_counter()
        rc, err = _run_cli(capsys, argv)
        _assert_one_line_refusal(rc, err, "--out", "read-only")
        assert time.perf_counter() - t0 < 5, argv  # found at the start, not after the work
    assert list(ro.iterdir()) == []


@pytest.mark.parametrize("command", [
    ["train", "meta", "--steps", "10"], ["infer", str(EPISODE)], ["render", str(EPISODE)],
    ["simulate", "--seed", "1"], ["scenario", "--seed", "1"]])
def test_bad_out_is_found_before_the_work(tmp_path, capsys, command):
    fifo = tmp_path / ("out" + {"train": ".pt", "infer": ".csv", "render": ".gif"}.get(command[0], ".json"))
    os.mkfifo(fifo)
    t0 = time.perf_counter()
    rc, err = _run_cli(capsys, command + ["--out", fifo])
    _assert_one_line_refusal(rc, err, "--out")
    assert time.perf_counter() - t0 < 5
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


# ---------------------------------------------------------------------- the file writer
def test_a_failed_write_leaves_the_destination_and_no_temporary(tmp_path):
    dest = tmp_path / "d.txt"
    dest.write_text("before")
    for exc in (RuntimeError("boom"), KeyboardInterrupt()):
        with pytest.raises(type(exc)):
            with output.output_path(dest) as tmp:
                tmp.write_text("half")
                raise exc
        assert dest.read_text() == "before"
        assert sorted(p.name for p in tmp_path.iterdir()) == ["d.txt"]


def test_temporary_names_are_unique_and_keep_the_suffix(tmp_path):
    dest = tmp_path / "fig.pdf"
    with output.output_path(dest) as a, output.output_path(dest) as b:
        assert a != b and a.parent == b.parent == tmp_path
        assert a.suffix == b.suffix == ".pdf"
        a.write_text("a")
        b.write_text("b")
    assert dest.read_text() == "a"  # the last to finish wins; neither failed


def test_new_files_get_ordinary_permissions_and_existing_keep_theirs(tmp_path):
    mask = os.umask(0o022)
    os.umask(mask)
    output.write_text(tmp_path / "new.txt", "x")
    assert stat.S_IMODE(os.stat(tmp_path / "new.txt").st_mode) == 0o666 & ~mask
    os.chmod(tmp_path / "new.txt", 0o640)
    output.write_text(tmp_path / "new.txt", "y")
    assert stat.S_IMODE(os.stat(tmp_path / "new.txt").st_mode) == 0o640


def test_a_full_disk_is_one_line_naming_the_path_and_exit_code_1(tmp_path, capsys, monkeypatch):
    def no_space(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(output.os, "fsync", no_space)
    out = tmp_path / "s.json"
    rc, err = _run_cli(capsys, ["scenario", "--seed", "1", "--out", out])
    _assert_one_line_refusal(rc, err, str(out), "No space left on device", code=1)
    assert list(tmp_path.iterdir()) == []


def test_an_interrupted_checkpoint_write_keeps_the_earlier_checkpoint(tmp_path, monkeypatch):
    import torch

    from ppl_publicself.policies import PolicyNet, save_checkpoint

    net = PolicyNet(4, (8,), {"role": "meta"})
    path = tmp_path / "m.pt"
    save_checkpoint(net, path)
    before = path.read_bytes()

    def torn_save(obj, f):
        Path(f).write_bytes(b"half a checkpoint")
        raise KeyboardInterrupt

    monkeypatch.setattr(torch, "save", torn_save)
    with pytest.raises(KeyboardInterrupt):
        save_checkpoint(net, path)
    assert path.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["m.pt"]


_WRITER = textwrap.dedent("""
    import json, os, sys, time
    from ppl_publicself.output import write_json
    path, me, go, seconds = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])
    print("ready", flush=True)
    while not os.path.exists(go):
        time.sleep(0.005)
    ok = failed = 0
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            write_json(path, {"writer": me, "n": ok, "pad": me * 50000})
            ok += 1
        except Exception as e:
            failed += 1
            print(repr(e), file=sys.stderr)
    print(json.dumps({"ok": ok, "failed": failed}), flush=True)
""")

_READER = textwrap.dedent("""
    import json, os, sys, time
    path, go, seconds = sys.argv[1], sys.argv[2], float(sys.argv[3])
    print("ready", flush=True)
    while not os.path.exists(go):
        time.sleep(0.005)
    reads = torn = 0
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        with open(path, "rb") as fh:
            data = fh.read()
        try:
            d = json.loads(data)
            assert len(d["pad"]) == 50000 and d["pad"] == d["writer"] * 50000
        except Exception:
            torn += 1
        reads += 1
    print(json.dumps({"reads": reads, "torn": torn}), flush=True)
""")


def test_two_writers_and_a_reader_of_one_path(tmp_path):
    """Two processes rewrite one file through the writer for 2 s while a third reads it: every
    write succeeds, every read is a complete file, and no temporary file is left behind."""
    path, go = tmp_path / "shared.json", tmp_path / "go"
    output.write_json(path, {"writer": "0", "n": 0, "pad": "0" * 50000})
    (tmp_path / "writer.py").write_text(_WRITER)
    (tmp_path / "reader.py").write_text(_READER)
    env = _subprocess_env()
    procs = [subprocess.Popen([sys.executable, str(tmp_path / "writer.py"), str(path), w, str(go), "2"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env) for w in "ab"]
    procs.append(subprocess.Popen([sys.executable, str(tmp_path / "reader.py"), str(path), str(go), "2"],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env))
    for p in procs:
        assert p.stdout.readline().strip() == "ready"
    go.touch()
    results = []
    for p in procs:
        out, err = p.communicate(timeout=60)
        assert p.returncode == 0, err
        results.append(json.loads(out.strip().splitlines()[-1]))
    (a, b, r) = results
    assert a["failed"] == 0 and b["failed"] == 0, results
    assert a["ok"] > 5 and b["ok"] > 5, results
    assert r["reads"] > 5 and r["torn"] == 0, results
    assert sorted(p.name for p in tmp_path.iterdir()) == ["go", "reader.py", "shared.json", "writer.py"]


# ---------------------------------------------------------------------- folders swapped whole
def _earlier_result(folder: Path) -> dict[str, str]:
    (folder / "figures").mkdir(parents=True)
    (folder / "posteriors").mkdir()
    (folder / "report.md").write_text("# earlier report\n")
    (folder / "claims.json").write_text('[{"claim": "earlier"}]\n')
    (folder / "figures" / "a.png").write_bytes(os.urandom(300))
    (folder / "posteriors" / "a.csv").write_text("t,p_apple,p_pear\n0,0.5,0.5\n")
    return _hashes(folder)


@pytest.mark.parametrize("exc", [KeyboardInterrupt, RuntimeError, OSError])
def test_an_interrupted_folder_write_leaves_the_earlier_result_byte_identical(tmp_path, exc):
    folder = tmp_path / "reproduction"
    before = _earlier_result(folder)
    with pytest.raises(exc):
        with output.output_folder(folder, known=("report.md", "claims.json", "figures", "posteriors")) as stage:
            output.write_text(stage / "report.md", "# new report\n")
            (stage / "posteriors").mkdir()
            output.write_text(stage / "posteriors" / "a.csv", "t,p_apple,p_pear\n0,1,0\n")
            raise exc()
    assert _hashes(folder) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["reproduction"]  # no staging folder left


def test_a_finished_folder_write_replaces_the_whole_folder(tmp_path):
    folder = tmp_path / "study"
    folder.mkdir()
    (folder / "study.csv").write_text("old")
    (folder / "study.png").write_text("old picture")
    with output.output_folder(folder, known=("study.csv", "study.png")) as stage:
        output.write_text(stage / "study.csv", "new")
    assert sorted(p.name for p in folder.iterdir()) == ["study.csv"]  # no stale picture beside new numbers
    assert (folder / "study.csv").read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["study"]


@pytest.mark.parametrize("setup, words", [
    (lambda p: p.write_text("a file"), "is a file"),
    (lambda p: (p.mkdir(), (p / "notes.txt").write_text("mine")), "notes.txt"),
    (lambda p: p.symlink_to(p.parent), "symbolic link"),
])
def test_folder_outputs_refuse_what_a_swap_would_destroy(tmp_path, capsys, setup, words):
    folder = tmp_path / "out"
    setup(folder)
    before = _hashes(tmp_path)
    for cmd in ("reproduce", "study", "demo"):
        rc, err = _run_cli(capsys, [cmd, "--out", folder])
        _assert_one_line_refusal(rc, err, "--out", words)
    assert _hashes(tmp_path) == before


def test_the_current_folder_is_never_swapped(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for out in (".", str(tmp_path), str(tmp_path.parent)):
        rc, err = _run_cli(capsys, ["reproduce", "--out", out])
        _assert_one_line_refusal(rc, err, "--out")


_INTERRUPTIBLE_REPRODUCE = textwrap.dedent("""
    import signal, sys, time
    signal.signal(signal.SIGINT, signal.default_int_handler)  # as at a terminal, even if pytest ignores SIGINT
    import ppl_publicself.paper.reproduce as R
    from ppl_publicself.cli import main
    from ppl_publicself.output import write_text

    def slow_reproduce_into(out, **kw):  # a stand-in for the real work: writes, then takes its time
        (out / "posteriors").mkdir(parents=True, exist_ok=True)
        write_text(out / "posteriors" / "a.csv", "t,p_apple,p_pear\\n0,1,0\\n")
        write_text(out / "report.md", "# half-made report\\n")
        print("ready", flush=True)
        time.sleep(60)

    R.reproduce_into = slow_reproduce_into
    sys.exit(main(["reproduce", "--out", sys.argv[1]]))
""")


def _interrupt(tmp_path, script_text, arg, *, wait=0.0, timeout=120):
    """Run ``script_text`` as ``job.py ARG`` in a subprocess, send it SIGINT once it prints
    "ready" (and ``wait`` seconds more); its exit code and stderr."""
    script = tmp_path / "job.py"
    script.write_text(script_text)
    p = subprocess.Popen([sys.executable, str(script), str(arg)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, env=_subprocess_env())
    assert p.stdout.readline().strip() == "ready"
    time.sleep(wait)
    p.send_signal(signal.SIGINT)
    try:  # generous: a loaded machine takes a while to get back to Python from a long native call
        _, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        p.kill()
        _, err = p.communicate()
        # what the job said before it was killed (a swallowed KeyboardInterrupt prints its traceback)
        raise AssertionError(f"no exit within {timeout} s of the SIGINT; its stderr ended with: {err[-3000:]!r}") from None
    return p.returncode, err


def test_sigint_to_reproduce_over_an_earlier_result(tmp_path):
    """Ctrl-C in ``publicself reproduce`` midway: exit code 130, one line, no traceback, and the
    earlier result folder byte-identical."""
    folder = tmp_path / "reproduction"
    before = _earlier_result(folder)
    rc, err = _interrupt(tmp_path, _INTERRUPTIBLE_REPRODUCE, folder)
    assert rc == 130, err
    assert "Traceback" not in err and err.strip().splitlines() == [err.strip()] and "interrupted" in err
    assert _hashes(folder) == before
    assert sorted(x.name for x in tmp_path.iterdir()) == ["job.py", "reproduction"]


_INTERRUPTIBLE_TRAIN = textwrap.dedent("""
    import signal, sys
    signal.signal(signal.SIGINT, signal.default_int_handler)  # as at a terminal, even if pytest ignores SIGINT
    import stable_baselines3
    from ppl_publicself.cli import main

    learn = stable_baselines3.PPO.learn

    def announced_learn(self, *a, **k):  # the real training, announced once it starts
        print("ready", flush=True)
        return learn(self, *a, **k)

    stable_baselines3.PPO.learn = announced_learn
    sys.exit(main(["train", "meta", "--steps", "10000000", "--envs", "1", "--out", sys.argv[1]]))
""")


def test_sigint_to_train_keeps_the_earlier_checkpoint(tmp_path):
    """A real Ctrl-C in the middle of ``publicself train``: exit code 130, one line, the earlier
    checkpoint at ``--out`` byte-identical, and nothing else left in its folder."""
    from ppl_publicself.policies.likelihood import shipped_checkpoint

    folder = tmp_path / "policies"
    folder.mkdir()
    ckpt = folder / "pi_meta.pt"
    ckpt.write_bytes(shipped_checkpoint("pi_meta").read_bytes())
    before = _hashes(folder)
    rc, err = _interrupt(tmp_path, _INTERRUPTIBLE_TRAIN, ckpt, wait=1.0, timeout=60)  # into the PPO updates
    assert rc == 130, err
    assert "Traceback" not in err and "Warning" not in err
    lines = [ln for ln in re.split(r"[\r\n]+", err.strip()) if ln.strip() and not ln.startswith("train meta:")]
    assert lines == ["publicself train: interrupted (no output file was left half-written)"], err  # beside the progress bar
    assert _hashes(folder) == before


def test_sigint_during_the_swap_is_held_until_it_is_done(tmp_path, monkeypatch):
    folder = tmp_path / "r"
    _earlier_result(folder)
    real_rename = os.rename

    def rename_then_ctrl_c(a, b):
        real_rename(a, b)
        os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C between "old aside" and "new in"

    monkeypatch.setattr(output.os, "rename", rename_then_ctrl_c)
    with pytest.raises(KeyboardInterrupt):
        with output.output_folder(folder, known=("report.md", "claims.json", "figures", "posteriors")) as stage:
            output.write_text(stage / "report.md", "# new\n")
    # the interrupt arrived after the swap completed: the new result, whole, and nothing aside
    assert sorted(p.name for p in folder.iterdir()) == ["report.md"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]


def test_demo_stages_its_whole_folder_and_replaces_an_earlier_demo(tmp_path, capsys, monkeypatch):
    """``demo`` writes its picture, GIF and reproduction into one staged folder (the heavy parts
    replaced by stand-ins here) and swaps it in over an earlier demo."""
    from ppl_publicself import cli
    from ppl_publicself.paper import reproduce as R
    from ppl_publicself.world import render

    def quick_gif(ep, out, **kw):
        render.save_gif([render.birds_eye(ep.config, ep.scenario, ep.poses[0])], out)

    def quick_reproduce_into(out, **kw):
        (out / "figures").mkdir()
        output.write_text(out / "report.md", "# report\n")
        output.write_json(out / "claims.json", [])
        return {"claims": [], "wall_time_s": 0.0, "out": str(out)}

    monkeypatch.setattr(cli, "render_episode", quick_gif)
    monkeypatch.setattr(R, "reproduce_into", quick_reproduce_into)
    folder = tmp_path / "demo_out"
    _earlier_result(folder)
    (folder / "world.png").write_text("earlier picture")
    rc, err = _run_cli(capsys, ["demo", "--out", folder])
    assert rc == 0, err
    assert sorted(p.name for p in folder.iterdir()) == ["blind_pi_a.gif", "claims.json", "figures", "report.md",
                                                        "world.png"]
    assert (folder / "world.png").read_bytes().startswith(b"\x89PNG")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["demo_out"]


# ---------------------------------------------------------------------- the top-level handler
def test_keyboard_interrupt_in_a_command_is_exit_130_one_line(monkeypatch, capsys):
    from ppl_publicself import cli

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "_cmd_evaluate", interrupted)
    rc, err = _run_cli(capsys, ["evaluate", "random"])
    _assert_one_line_refusal(rc, err, "interrupted", code=130)


def test_os_errors_are_exit_1_one_line_naming_the_path(monkeypatch, capsys, tmp_path):
    from ppl_publicself import cli

    def vanished(args):
        raise FileNotFoundError(errno.ENOENT, "No such file or directory", str(tmp_path / "gone.pt"))

    monkeypatch.setattr(cli, "_cmd_evaluate", vanished)
    rc, err = _run_cli(capsys, ["evaluate", "random"])
    _assert_one_line_refusal(rc, err, "gone.pt", "No such file or directory", code=1)


# ---------------------------------------------------------------------- bad command-line arguments
BAD_ARGUMENTS = [
    # seeds: numpy takes 0 <= seed < 2**32
    (["scenario", "--seed", "-1", "--out", "{t}/s.json"], "--seed"),
    (["scenario", "--seed", str(2**32), "--out", "{t}/s.json"], "--seed"),
    (["scenario", "--seed", "1.5", "--out", "{t}/s.json"], "--seed"),
    (["simulate", "--seed", "-7", "--out", "{t}/e.json"], "--seed"),
    (["train", "meta", "--seed", str(10**30), "--out", "{t}/m.pt"], "--seed"),
    (["evaluate", "random", "--seed", "-1"], "--seed"),
    (["infer", "{ep}", "--seed", "-1", "--out", "{t}/p.csv"], "--seed"),
    (["reproduce", "--seed", "-2", "--out", "{t}/r"], "--seed"),
    (["study", "--seed", str(2**40), "--out", "{t}/s"], "--seed"),
    (["demo", "--seed", "-1", "--out", "{t}/d"], "--seed"),
    # frames per second: finite, 0.1 .. 100
    (["render", "{ep}", "--out", "{t}/e.gif", "--fps", "nan"], "--fps"),
    (["render", "{ep}", "--out", "{t}/e.gif", "--fps", "inf"], "--fps"),
    (["render", "{ep}", "--out", "{t}/e.gif", "--fps", "-inf"], "--fps"),
    (["render", "{ep}", "--out", "{t}/e.gif", "--fps", "1e-9"], "--fps"),
    (["render", "{ep}", "--out", "{t}/e.gif", "--fps", "0"], "--fps"),
    (["render", "{ep}", "--out", "{t}/e.gif", "--fps", "-3"], "--fps"),
    (["render", "{ep}", "--out", "{t}/e.gif", "--fps", "1e9"], "--fps"),
    (["render", "{ep}", "--out", "{t}/e.gif", "--fps", "six"], "--fps"),
    (["render", "{ep}", "--out", "{t}/e.png", "--step", "-1"], "--step"),
    (["render", "{ep}", "--out", "{t}/e.png", "--step", "99"], "--step"),
    # training sizes
    (["train", "meta", "--envs", "0", "--out", "{t}/m.pt"], "--envs"),
    (["train", "meta", "--envs", "-4", "--out", "{t}/m.pt"], "--envs"),
    (["train", "meta", "--envs", "100000", "--out", "{t}/m.pt"], "--envs"),
    (["train", "meta", "--threads", "-1", "--out", "{t}/m.pt"], "--threads"),
    (["train", "meta", "--threads", "0", "--out", "{t}/m.pt"], "--threads"),
    (["train", "meta", "--steps", "0", "--out", "{t}/m.pt"], "--steps"),
    (["evaluate", "random", "--episodes", "0"], "--episodes"),
    # study and particles
    (["study", "--per-type", "0", "--out", "{t}/s"], "--per-type"),
    (["study", "--per-type", "-3", "--out", "{t}/s"], "--per-type"),
    (["study", "--per-type", "1000000", "--out", "{t}/s"], "--per-type"),
    (["study", "--particles", "0", "--out", "{t}/s"], "--particles"),
    (["reproduce", "--particles", "1000000000", "--out", "{t}/r"], "--particles"),
    (["infer", "{ep}", "--engine", "sis", "--particles", "1000000000", "--out", "{t}/p.csv"], "--particles"),
    (["infer", "{ep}", "--engine", "sis", "--particles", "0", "--out", "{t}/p.csv"], "--particles"),
    (["infer", "{ep}", "--engine", "sis", "--particles", "-5", "--out", "{t}/p.csv"], "--particles"),
    (["infer", "{ep}", "--engine", "sis", "--islands", "0", "--out", "{t}/p.csv"], "--islands"),
    (["infer", "{ep}", "--warn-se", "nan", "--out", "{t}/p.csv"], "--warn-se"),
    (["infer", "{ep}", "--warn-se", "0", "--out", "{t}/p.csv"], "--warn-se"),
    (["infer", "{ep}", "--rationality", "inf", "--out", "{t}/p.csv"], "--rationality"),
    (["infer", "{ep}", "--rationality", "-1", "--out", "{t}/p.csv"], "--rationality"),
    (["simulate", "--seed", "1", "--max-steps", "0", "--out", "{t}/e.json"], "--max-steps"),
    (["simulate", "--seed", "1", "--max-steps", "1000000000", "--out", "{t}/e.json"], "--max-steps"),
    # argparse's own refusals, also one line
    (["simulate", "--seed", "1", "--target", "banana", "--out", "{t}/e.json"], "--target"),
    (["scenario", "--seed", "1"], "--out"),
    (["scenario", "--seed", "1", "--out", "{t}/s.json", "--colour", "red"], "--colour"),
]


@pytest.mark.parametrize("argv, flag", BAD_ARGUMENTS, ids=[" ".join(a[:1] + a[-2:]) for a, _ in BAD_ARGUMENTS])
def test_bad_arguments_exit_2_one_line_naming_the_flag(tmp_path, capsys, argv, flag):
    argv = [a.format(t=tmp_path, ep=EPISODE) for a in argv]
    t0 = time.perf_counter()
    rc, err = _run_cli(capsys, argv)
    _assert_one_line_refusal(rc, err, flag)
    assert time.perf_counter() - t0 < 5
    assert list(tmp_path.iterdir()) == []


def test_cli_bounds_agree_with_the_library():
    from ppl_publicself import cli
    from ppl_publicself.paper import observer_study as study
    from ppl_publicself.policies import training

    from ppl_publicself.world import config

    assert cli.MAX_ENVS == training.MAX_ENVS and cli.MAX_PER_TYPE == study.MAX_PER_TYPE
    assert cli.MAX_STEPS == config.MAX_STEPS


# ---------------------------------------------------------------------- world settings and episode files
def _shipped_dict(name="simple_pi_a"):
    return json.loads((episodes_dir() / f"{name}.json").read_text())


HUGE_SETTINGS = [("substeps", 10**9), ("n_rays", 10**7), ("rows", 10**6), ("cols", 10**6), ("max_steps", 10**9),
                 ("n_apples", 10**6), ("n_pears", 10**5), ("view_range", 1e12)]


@pytest.mark.parametrize("key, value", HUGE_SETTINGS, ids=[k for k, _ in HUGE_SETTINGS])
def test_world_settings_have_upper_bounds(key, value):
    from ppl_publicself.errors import ConfigError
    from ppl_publicself.world import WorldConfig

    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match=rf"^{key} = .*(from|at most)"):
        WorldConfig(**{key: value})
    assert time.perf_counter() - t0 < 1


def test_too_many_walls_is_refused():
    from ppl_publicself.errors import ConfigError
    from ppl_publicself.world import WorldConfig

    walls = tuple(((c % 25, 0), (c % 25, 1)) for c in range(5000))
    with pytest.raises(ConfigError, match="^walls = '5000 segments': at most"):
        WorldConfig(walls=walls)


@pytest.mark.parametrize("key, value", [("substeps", 1_000_000_000), ("n_rays", 10**8), ("max_steps", 10**12)])
def test_huge_world_settings_in_an_episode_file_are_refused_before_the_replay(tmp_path, capsys, key, value):
    d = _shipped_dict()
    d["world"][key] = value
    f = tmp_path / "ep.json"
    f.write_text(json.dumps(d))
    t0 = time.perf_counter()
    rc, err = _run_cli(capsys, ["render", f, "--out", tmp_path / "x.gif"])
    _assert_one_line_refusal(rc, err, f"world.{key}", str(f))
    assert time.perf_counter() - t0 < 5  # refused at validation, not after a replay
    assert not (tmp_path / "x.gif").exists()


@pytest.mark.parametrize("change, field", [
    (lambda d: d["outcome"].update({"return": d["outcome"]["return"] + 1.0}), "outcome.return"),
    (lambda d: d["outcome"].update({"touched_kind": "pear" if d["outcome"]["touched_kind"] == "apple" else "apple"}),
     "outcome.touched_kind"),
    (lambda d: d.update({"target": "pear" if d["target"] == "apple" else "apple"}), "outcome.return"),
], ids=["return", "touched_kind", "target"])
def test_episode_metadata_that_contradicts_the_replay_is_refused(change, field):
    from ppl_publicself.errors import EpisodeError
    from ppl_publicself.world import Episode

    d = _shipped_dict()
    Episode.from_dict(json.loads(json.dumps(d)))  # the shipped file is consistent
    change(d)
    with pytest.raises(EpisodeError, match=rf"^{re.escape(field)} = .*does not match the replay"):
        Episode.from_dict(d)


def test_unknown_keys_in_a_fruit_are_refused_like_those_in_actor():
    from ppl_publicself.errors import ScenarioError
    from ppl_publicself.world import Scenario, WorldConfig

    d = _shipped_dict()["scenario"]
    d["fruits"][1]["colour"] = "red"
    with pytest.raises(ScenarioError, match=r"^fruits\[1\]\.colour = 'red': allowed keys are 'kind' and 'cell'"):
        Scenario.from_dict(d, WorldConfig())
    d["fruits"][1].pop("colour")
    d["actor"]["speed"] = 2
    with pytest.raises(ScenarioError, match=r"^actor\.speed = 2"):
        Scenario.from_dict(d, WorldConfig())


# ---------------------------------------------------------------------- the GIF is streamed
def test_gif_frames_are_encoded_as_they_are_drawn(tmp_path, monkeypatch):
    """Each frame reaches the encoder before the next is drawn (memory does not grow with the
    episode), and the file decodes to the same frames, durations and looping."""
    import numpy as np
    from PIL import GifImagePlugin, Image, ImageSequence

    from ppl_publicself.world import render

    rng = np.random.default_rng(3)
    frames = [(rng.integers(0, 4, (30, 50, 3)) * 80).astype(np.uint8) for _ in range(7)]
    drawn, encoded_when = [], []

    def gen():
        for f in frames:
            drawn.append(1)
            yield f

    real = GifImagePlugin.getdata
    monkeypatch.setattr(GifImagePlugin, "getdata", lambda im, *a, **k: encoded_when.append(len(drawn)) or real(im, *a, **k))
    render.save_gif(gen(), tmp_path / "x.gif", fps=5)
    assert encoded_when == list(range(1, 8))  # frame i encoded when i frames had been drawn
    with Image.open(tmp_path / "x.gif") as im:
        assert im.n_frames == 7 and im.info["loop"] == 0
        for f, fr in zip(frames, ImageSequence.Iterator(im)):
            assert fr.info["duration"] == 200
            assert np.array_equal(np.asarray(fr.convert("RGB")), f)
    with pytest.raises(ValueError, match="at least one frame"):
        render.save_gif(iter([]), tmp_path / "y.gif")
    assert not (tmp_path / "y.gif").exists()


def test_render_cli_writes_every_step_as_a_frame(tmp_path, capsys):
    from PIL import Image

    from ppl_publicself.world import Episode

    src = episodes_dir() / "simple_pi_a.json"
    rc, err = _run_cli(capsys, ["render", src, "--out", tmp_path / "e.gif"])
    assert rc == 0, err
    with Image.open(tmp_path / "e.gif") as im:
        assert im.n_frames == len(Episode.load(src)) + 1


# ---------------------------------------------------------------------- checkpoints and pi_meta's world
def test_a_checkpoint_with_nan_weights_is_refused(tmp_path, capsys):
    import torch

    from ppl_publicself.policies import CheckpointError, load_checkpoint, save_checkpoint
    from ppl_publicself.policies.likelihood import shipped_checkpoint

    net = load_checkpoint(shipped_checkpoint("pi_meta"))
    with torch.no_grad():
        next(iter(net.parameters()))[0, 0] = float("nan")
    save_checkpoint(net, tmp_path / "bad.pt")
    with pytest.raises(CheckpointError, match="NaN or infinite weights"):
        load_checkpoint(tmp_path / "bad.pt")
    rc, err = _run_cli(capsys, ["infer", episodes_dir() / "simple_pi_a.json", "--likelihood", tmp_path / "bad.pt",
                                "--out", tmp_path / "p.csv"])
    _assert_one_line_refusal(rc, err, "NaN or infinite weights", "bad.pt")
    assert not (tmp_path / "p.csv").exists()


ACTOR_SIDE = [("inertia", 0.3), ("turn_deg", 45.0), ("fov_deg", 120.0), ("n_apples", 1), ("substeps", 8),
              ("walls", (((12, 0), (12, 3)),)), ("reward_other", 0.0), ("n_rays", 32)]


@pytest.mark.parametrize("key, value", ACTOR_SIDE, ids=[k for k, _ in ACTOR_SIDE])
def test_pi_meta_is_checked_against_every_actor_side_world_setting(key, value):
    from ppl_publicself import models
    from ppl_publicself.world import WorldConfig, random_scenario, replay

    cfg = WorldConfig(**{key: value})
    ep = replay(random_scenario(0, cfg), [0, 2, 0], cfg)
    with pytest.raises(InputError, match=rf"^world\.{key} = .*pi_meta\.pt was trained with {key} = "):
        models.make("btom").condition(ep)
    models.make("btom", likelihood="heuristic").condition(ep)  # the heuristic likelihood has no trained world


@pytest.mark.parametrize("changes", [dict(assumed_fov_deg=180.0), dict(assumed_range=4.0), dict(max_steps=500)])
def test_pi_meta_accepts_worlds_that_differ_only_on_the_observer_side(changes):
    from ppl_publicself import models
    from ppl_publicself.world import WorldConfig, random_scenario, replay

    cfg = WorldConfig(**changes)
    ep = replay(random_scenario(0, cfg), [0, 2, 0], cfg)
    models.make("publicself").condition(ep)


# ---------------------------------------------------------------------- bad posterior CSVs for plot
BAD_CSVS = [
    (b"", "empty"),
    (b"t,p_apple,p_pear\n", "no rows"),
    (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + bytes(range(256)), "UTF-8"),
    (b"t,p_apple,p_pear\n0\x00,0.5,0.5\n", "NUL"),
    (b"t,p_apple,p_pear\n0,0.5,0.5\n1,high,low\n", "p_apple[1]"),
    (b"t,p_apple,p_pear\nzero,0.5,0.5\n", "t[0]"),
    (b"t,p_apple,p_pear,se\n0,0.5,0.5,wide\n", "se[0]"),
    (b"t,p_apple,p_pear\n0,1.5,-0.5\n", "p_apple[0]"),
    (b"t,p_apple,p_pear\ninf,0.5,0.5\n", "t[0]"),
    (b"a,b\n1,2\n", "columns"),
    (b't,p_apple,p_pear\n0,"0.5\n', "CSV"),
    # issue 24: what the plot relies on besides each value's range
    (b"t,p_apple,p_pear,se\n0,0.5,0.5,0\n1,0.6,0.4,-0.1\n", "se[1]"),
    (b"t,p_apple,p_pear,se\n0,0.5,0.5,inf\n", "se[0]"),
    (b"t,p_apple,p_pear,se\n0,0.5,0.5,-inf\n", "se[0]"),
    (b"t,p_apple,p_pear\n1,0.5,0.5\n0,0.6,0.4\n", "t[1]"),
    (b"t,p_apple,p_pear\n0,0.5,0.5\n0,0.6,0.4\n", "increase strictly"),
    (b"t,p_apple,p_pear\n0,0.9,0.9\n", "sum to 1"),
]


@pytest.mark.parametrize("data, words", BAD_CSVS, ids=[w for _, w in BAD_CSVS])
def test_plot_refuses_bad_csvs_and_draws_nothing(tmp_path, capsys, data, words):
    csv = tmp_path / "post.csv"
    csv.write_bytes(data)
    rc, err = _run_cli(capsys, ["plot", csv, "--out", tmp_path / "p.png"])
    _assert_one_line_refusal(rc, err, words)
    assert not (tmp_path / "p.png").exists()


def test_plot_writes_the_format_its_suffix_names(tmp_path, capsys):
    csv = tmp_path / "post.csv"
    csv.write_text("t,p_apple,p_pear,se\n0,0.5,0.5,\n1,0.7,0.3,0.01\n2,0.9,0.1,0.02\n")
    for suffix, magic in ((".pdf", b"%PDF"), (".png", b"\x89PNG"), (".svg", b"<?xml")):
        rc, _ = _run_cli(capsys, ["plot", csv, "--out", tmp_path / f"p{suffix}"])
        assert rc == 0 and (tmp_path / f"p{suffix}").read_bytes().startswith(magic)
    for bad in ("p.docx", "p"):
        rc, err = _run_cli(capsys, ["plot", csv, "--out", tmp_path / bad])
        _assert_one_line_refusal(rc, err, "--out", ".pdf")


# ---------------------------------------------------------------------- bad JSON files
def _scenario_bytes(minimal_scenario_dict) -> bytes:
    return json.dumps(minimal_scenario_dict).encode()


def _heading(value: bytes):
    """A maker that sets the first ``heading_deg`` to ``value`` (raw JSON text)."""
    return lambda good: re.sub(rb'("heading_deg": )-?[0-9.]+', lambda m: m.group(1) + value, good, count=1)


BAD_JSON = [
    (lambda good: b"\xff\xfe" + good, "UTF-8"),
    (lambda good: good.replace(b'"apple"', b'"\xe9pple"', 1), "UTF-8"),
    (lambda good: b"[" * 100_000 + b"]" * 100_000, "nested"),
    (lambda good: b"[" * 200 + b"]" * 200, "nested"),
    (lambda good: b'{"fruits": ' + b"[" * 50 + b"]" * 50 + b"}", "nested"),
    (_heading(b"9" * 5000), "digits"),
    (lambda good: re.sub(rb'("cell": \[\s*)(\d+)', lambda m: m.group(1) + m.group(2) + b"0" * 40, good, count=1), "digits"),
    (_heading(b"NaN"), "NaN"),
    (_heading(b"-Infinity"), "Infinity"),
    (_heading(b"1e999"), "1e999"),
    (lambda good: good[: len(good) // 2], "not valid JSON"),
    (lambda good: b"", "not valid JSON"),
]


@pytest.mark.parametrize("make, words", BAD_JSON, ids=[f"{i}-{w}" for i, (_, w) in enumerate(BAD_JSON)])
def test_bad_scenario_json_is_one_line(tmp_path, capsys, minimal_scenario_dict, make, words):
    f = tmp_path / "s.json"
    f.write_bytes(make(_scenario_bytes(minimal_scenario_dict)))
    rc, err = _run_cli(capsys, ["simulate", "--scenario", f, "--out", tmp_path / "e.json"])
    _assert_one_line_refusal(rc, err, words)
    assert not (tmp_path / "e.json").exists()


@pytest.mark.parametrize("make, words", BAD_JSON, ids=[f"{i}-{w}" for i, (_, w) in enumerate(BAD_JSON)])
def test_bad_episode_json_is_one_line(tmp_path, capsys, make, words):
    f = tmp_path / "ep.json"
    good = EPISODE.read_bytes()
    bad = make(good)
    assert bad != good
    f.write_bytes(bad)
    for argv in (["render", f, "--out", tmp_path / "e.png"], ["infer", f, "--out", tmp_path / "p.csv"],
                 ["simulate", "--scenario", EPISODE, "--actions", f, "--out", tmp_path / "x.json"]):
        rc, err = _run_cli(capsys, argv)
        _assert_one_line_refusal(rc, err, words)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ep.json"]


def test_json_inputs_that_are_not_regular_files(tmp_path, capsys):
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)  # reading it would block forever
    for argv in (["simulate", "--scenario", fifo, "--out", tmp_path / "e.json"],
                 ["render", fifo, "--out", tmp_path / "e.gif"],
                 ["render", tmp_path, "--out", tmp_path / "e.gif"]):
        rc, err = _run_cli(capsys, argv)
        _assert_one_line_refusal(rc, err, "not a regular file")


# ---------------------------------------------------------------------- seeded fuzz
#: (base command line, {flag: kind}) for each command; kinds name a family of values
FUZZ_COMMANDS = {
    "scenario": (["scenario", "--out", "{t}/s.json"], {"--seed": ("int", 0, 2**32 - 1)}),
    "simulate": (["simulate", "--out", "{t}/e.json"], {"--seed": ("int", 0, 2**32 - 1), "--max-steps": ("int", 1, 100_000),
                                                      "--target": ("choice",)}),
    "render": (["render", "{ep}", "--out", "{t}/e.gif"], {"--fps": ("float", 0.1, 100), "--step": ("int", 0, 100_000)}),
    "train": (["train", "meta", "--out", "{t}/m.pt"], {"--steps": ("int", 1, 10**10), "--seed": ("int", 0, 2**32 - 1),
                                                       "--envs": ("int", 1, 1024), "--threads": ("int", 1, 1024),
                                                       "--intention": ("choice",)}),
    "evaluate": (["evaluate", "random"], {"--episodes": ("int", 1, 10**7), "--seed": ("int", 0, 2**32 - 1)}),
    "infer": (["infer", "{ep}", "--out", "{t}/p.csv"], {"--particles": ("int", 1, 10**7), "--islands": ("int", 1, 10**7),
                                                        "--seed": ("int", 0, 2**32 - 1), "--warn-se": ("float", 0, 1),
                                                        "--rationality": ("float", 0, 1000), "--model": ("choice",),
                                                        "--belief": ("choice",), "--engine": ("choice",)}),
    "reproduce": (["reproduce", "--out", "{t}/r"], {"--particles": ("int", 1, 10**7), "--seed": ("int", 0, 2**32 - 1)}),
    "study": (["study", "--out", "{t}/s"], {"--per-type": ("int", 1, 10_000), "--particles": ("int", 1, 10**7),
                                             "--seed": ("int", 0, 2**32 - 1)}),
    "demo": (["demo", "--out", "{t}/d"], {"--seed": ("int", 0, 2**32 - 1)}),
}


def _bad_value(rng: random.Random, kind) -> str:
    """A value that the flag's kind refuses (never a valid one)."""
    family = kind[0]
    words = ["", "abc", "one", "1,5", "0x10", "1e3" if family == "int" else "1e400", "nan", "inf", "-inf", "NaN",
             "--", "\u00e9", "\U0001f600", "1/2", "+-1", "9" * rng.randint(400, 600)]
    if family == "choice":
        return rng.choice(["banana", "APPLE", "", "pi_a", "sis ", "exact", "\u00e9"])
    if family == "int":
        _, lo, hi = kind
        return rng.choice([str(lo - rng.randint(1, 10**6)), str(hi + rng.randint(1, 10**6)), str(-2**63),
                           str(10 ** rng.randint(20, 400)), f"{rng.uniform(1, 50):.3f}", rng.choice(words)])
    _, lo, hi = kind
    return rng.choice([repr(lo - rng.uniform(1e-9, 1e6)) if lo > 0 else repr(-rng.uniform(1e-6, 1e6)),
                       repr(hi + rng.uniform(1e-3, 1e9)), "1e-320" if lo > 0 else "-1e-9", rng.choice(words)])


def _fuzz_argvs(n: int, tmp_path) -> list[list[str]]:
    rng = random.Random(0)
    argvs = []
    while len(argvs) < n:
        cmd = rng.choice(sorted(FUZZ_COMMANDS))
        base, flags = FUZZ_COMMANDS[cmd]
        argv = [a.format(t=tmp_path, ep=EPISODE) for a in base]
        for flag in rng.sample(sorted(flags), rng.randint(1, min(3, len(flags)))):
            value = _bad_value(rng, flags[flag])
            if value.startswith("-") and rng.random() < 0.5:
                argv += [f"{flag}={value}"]  # the = form reaches the type check even for '-5'
            else:
                argv += [flag, value]
        if rng.random() < 0.1:
            argv.insert(rng.randrange(1, len(argv) + 1), rng.choice(["--bogus", "-z", "extra"]))
        argvs.append(argv)
    return argvs


def test_fuzz_bad_command_lines_never_traceback(tmp_path, capsys, monkeypatch):
    """300 seeded command lines, each with at least one bad value: all refused with exit code 2 and
    one line, before any command runs (commands are replaced by a tripwire)."""
    from ppl_publicself import cli

    def tripwire(args):
        raise AssertionError(f"a bad command line was accepted: {args}")

    for name in dir(cli):
        if name.startswith("_cmd_"):
            monkeypatch.setattr(cli, name, tripwire)
    argvs = _fuzz_argvs(300, tmp_path)
    for argv in argvs:
        rc, err = _run_cli(capsys, argv)
        assert rc == 2, (argv, err)
        assert "Traceback" not in err and len(err.strip().splitlines()) == 1, (argv, err)
    assert list(tmp_path.iterdir()) == []


def _mutations(rng: random.Random, good: bytes, n: int, sep: bytes = b": ") -> list[bytes]:
    """``n`` corrupt variants of ``good``: truncations, bytes that break UTF-8 or the structure,
    deep nesting, huge numbers, garbage. Digits are never inserted into the text (they could make a
    valid file with a huge world setting, a bound this issue does not cover)."""
    out = []
    structural = b'[]{}:,"\\ \tx'
    for _ in range(n):
        how = rng.randrange(7)
        if how == 0:
            b = good[: rng.randrange(len(good))]
        elif how == 1:
            i = rng.randrange(len(good))
            b = good[:i] + bytes([rng.choice([0x80, 0xC0, 0xFF, 0xFE, 0xED])]) + good[i + 1:]
        elif how == 2:
            b = bytearray(good)
            for _ in range(rng.randint(1, 5)):
                b[rng.randrange(len(b))] = rng.choice(structural)
            b = bytes(b)
        elif how == 3:
            d = rng.randint(33, 30_000)
            b = b"[" * d + good + b"]" * d
        elif how == 4:
            b = good.replace(sep, sep + b"7" * rng.randint(21, 5000) + b"0", 1)
        elif how == 5:
            b = good.replace(sep, sep + rng.choice([b"NaN, ", b"Infinity, ", b"1e999, ", b"-1e400, "]), 1)
        else:
            b = bytes(rng.randrange(256) for _ in range(rng.randint(0, 400)))
        out.append(b)
    return out


def test_fuzz_bad_json_and_csv_files_never_traceback(tmp_path, capsys, minimal_scenario_dict):
    """230 seeded corrupt files (scenarios, episodes, posterior CSVs) through the commands that
    read them: each ends in exit code 0 or 2, never a traceback or another exception."""
    rng = random.Random(0)
    f = tmp_path / "input"
    cases = []
    cases += [(b, ["simulate", "--scenario", f, "--seed", "0", "--max-steps", "3", "--out", tmp_path / "e.json"])
              for b in _mutations(rng, _scenario_bytes(minimal_scenario_dict), 120)]
    cases += [(b, ["render", f, "--out", tmp_path / "e.png", "--step", "0"])
              for b in _mutations(rng, EPISODE.read_bytes(), 60)]
    good_csv = b"t,p_apple,p_pear,se\n0,0.5,0.5,\n1,0.6,0.4,0.01\n2,0.8,0.2,0.02\n"
    cases += [(b, ["plot", f, "--out", tmp_path / "p.png"]) for b in _mutations(rng, good_csv, 50, sep=b"\n")]
    assert len(cases) >= 200
    codes = []
    for data, argv in cases:
        f.write_bytes(data)
        rc, err = _run_cli(capsys, argv)
        assert rc in (0, 2), (data[:200], argv, err)
        assert "Traceback" not in err, err
        if rc == 2:
            assert len(err.strip().splitlines()) == 1, (data[:200], err)
        codes.append(rc)
    assert codes.count(2) > 0.8 * len(codes)  # the corruptions are almost all refused
    assert not any(p.name.startswith(".") for p in tmp_path.iterdir())  # no temporary files left


# ---------------------------------------------------------------------- Python API boundary
def _episode():
    from ppl_publicself import Episode

    return Episode.load(EPISODE)  # actions 2, 0, 0, ...: every step observed under btom


def _heuristic():
    from ppl_publicself.policies import HeuristicLikelihood

    return HeuristicLikelihood()


BAD_MODEL_NUMBERS = [
    ("prior", (math.nan, 0.5)), ("prior", (math.inf, 0.5)), ("prior", (1.0, -math.inf)), ("prior", (1e308, 1e308)),
    ("prior", (-0.5, 1.5)), ("prior", (0.0, 0.0)), ("prior", (0.5,)), ("prior", (0.2, 0.3, 0.5)), ("prior", (True, False)),
    ("prior", "ab"), ("prior", 0.5), ("prior", np.array([[0.5, 0.5]])),
    ("rationality", math.nan), ("rationality", math.inf), ("rationality", -1.0), ("rationality", True),
    ("rationality", "2"), ("rationality", np.array([1.0])), ("rationality", np.float32("nan")),
    ("p_detect", math.nan), ("p_detect", math.inf), ("p_detect", -0.1), ("p_detect", 1.5), ("p_detect", np.True_),
    ("q_away", math.nan), ("q_away", -math.inf), ("q_away", 1.0 + 1e-9), ("q_away", None),
]


@pytest.mark.parametrize("name, value", BAD_MODEL_NUMBERS, ids=[f"{n}={v!r}" for n, v in BAD_MODEL_NUMBERS])
def test_make_refuses_non_finite_and_out_of_range_numbers(name, value):
    """Refused by ``models.make`` and by ``spec.replace`` alike, naming the field (a NaN or
    infinite prior used to pass and fail later as a Pyro ``Simplex`` error)."""
    from ppl_publicself import models

    with pytest.raises(InputError) as e:
        models.make("btom", likelihood="heuristic", **{name: value})
    assert e.value.field == name and str(e.value).startswith(f"{name} = "), str(e.value)
    with pytest.raises(InputError) as e:
        models.make("btom", likelihood="heuristic").replace(**{name: value})
    assert e.value.field == name


def test_make_takes_numpy_numbers_and_gives_the_same_bits():
    from ppl_publicself import inference, models

    ep = _episode()
    lik = _heuristic()
    py = models.make("publicself", belief="probabilistic", likelihood=lik, rationality=2.0, prior=(1.0, 3.0),
                     p_detect=0.5, q_away=0.25)
    npy = models.make("publicself", belief="probabilistic", likelihood=lik, rationality=np.float32(2.0),
                      prior=np.array([1, 3]), p_detect=np.float64(0.5), q_away=torch.tensor(0.25))
    assert npy.settings == py.settings
    assert all(type(v) is float for v in (npy.settings.rationality, npy.settings.p_detect, *npy.settings.prior))
    a, b = (inference.infer(ep, m, inference.SIS(exact_states=0, particles=40, max_particles=40, seed=1)) for m in (py, npy))
    np.testing.assert_array_equal(a.p_intention, b.p_intention)
    np.testing.assert_array_equal(a.log_evidence, b.log_evidence)
    np.testing.assert_array_equal(a.draws["known"], b.draws["known"])


def test_an_input_error_raised_under_a_pyro_trace_keeps_its_field_value_and_hint():
    """Pyro's trace re-raises a model's exception as ``type(e)(message + shapes) from e``: that
    used to be ``TypeError: InputError.__init__() missing 2 required positional arguments``."""
    from pyro import poutine

    def model():
        raise InputError("likelihood", "f", "fix it")

    with pytest.raises(InputError) as e:
        poutine.trace(model).get_trace()
    err = e.value
    assert (err.field, err.value, err.hint) == ("likelihood", "f", "fix it")
    assert str(err).startswith("likelihood = 'f': fix it") and "Trace Shapes" in str(err)
    assert err.original() is err.__cause__ and str(err.original()) == "likelihood = 'f': fix it"
    plain = InputError("a finished message")  # how Pyro (or pickle) rebuilds one
    assert str(plain) == "a finished message" and plain.field is None and plain.original() is plain
    back = pickle.loads(pickle.dumps(InputError("cols", 3, "use 4..99", source="w.json")))
    assert (back.field, back.value, back.hint, back.source, str(back)) == ("cols", 3, "use 4..99", "w.json",
                                                                         "w.json: cols = 3: use 4..99")
    with pytest.raises(TypeError):
        InputError("cols", 3)  # a value without a hint is still a mistake


def _wrong_shape(lik):
    """Right on ``check_likelihood``'s (3, D) batch, flattened on the model's (2, N, D) batches."""
    return lambda x, r=1.0: lik(x, r) if x.dim() == 2 else lik(x, r).reshape(-1, 5)


@pytest.mark.parametrize("engine", ["enumerate", "sis"])
def test_a_likelihood_error_inside_the_model_reaches_the_user_as_itself(engine):
    """The model's own error (detected inside its step, under Pyro's trace) reaches ``infer``'s
    caller as the InputError it is, without Pyro's shape table; under a user's own trace it
    stays an InputError with the same field."""
    from pyro import poutine

    from ppl_publicself import inference, models

    ep = _episode()
    spec = models.make("btom", likelihood=_wrong_shape(_heuristic()))
    eng = inference.Enumeration() if engine == "enumerate" else inference.SIS(exact_states=0, particles=20, max_particles=20)
    with pytest.raises(InputError) as e:
        inference.infer(ep, spec, eng)
    msg = str(e.value)
    assert e.value.field == "likelihood" and "Trace Shapes" not in msg
    assert "at step 0 (actions[0] = 2) it returned shape (4, 5) for features of shape (2, 2, 30), expected (2, 2, 5)" in msg
    model = spec.condition(ep)
    state: dict = {}
    with pytest.raises(InputError) as e:
        poutine.trace(poutine.enum(lambda: (model.init(state, 2), model.step(state, 0)),
                                   first_available_dim=-2)).get_trace()
    assert e.value.field == "likelihood" and "actions[0]" in str(e.value)


def _broken(kind):
    lik = _heuristic()

    def fn(x, r=1.0):
        out = lik(x, r)
        if x.dim() == 2:  # check_likelihood's batch: fine
            return out
        out = out.clone()
        if kind == "nan_apple":  # every row of the apple intention
            out[0] = math.nan
        elif kind == "nan_known":  # only rows of hypotheses in which a target fruit is known
            out = torch.where(x[..., 6:7] > 0, torch.full_like(out, math.nan), out)
        elif kind == "plus_inf":
            out[..., 0, 3] = math.inf
        elif kind == "all_minus_inf":
            out[..., 0, :] = -math.inf
        return out

    return fn


BROKEN = [("nan_apple", r"\d+ of \d+ rows hold NaN"), ("nan_known", r"\d+ of \d+ rows hold NaN"),
          ("plus_inf", r"\d+ of \d+ rows hold \+inf"), ("all_minus_inf", r"\d+ of \d+ rows are -inf for every action")]


@pytest.mark.parametrize("kind, words", BROKEN, ids=[k for k, _ in BROKEN])
@pytest.mark.parametrize("engine", ["sis_no_draws", "sis", "enumerate"])
def test_a_likelihood_giving_nan_or_plus_inf_is_refused_naming_it_and_the_step(kind, words, engine):
    """It used to give P(apple) = NaN silently (SIS, draws=0), an "invalid multinomial
    distribution" error (with draws), or a silently wrong answer (NaN rows dropped as impossible)."""
    from ppl_publicself import inference, models

    eng = {"sis_no_draws": inference.SIS(exact_states=0, particles=30, max_particles=30, draws=0), "sis": inference.SIS(exact_states=0, particles=30, max_particles=30),
           "enumerate": inference.Enumeration()}[engine]
    fn = _broken(kind)
    with pytest.raises(InputError) as e:
        inference.infer(_episode(), models.make("btom", belief="probabilistic", likelihood=fn), eng)
    assert e.value.field == "likelihood" and e.value.value is fn
    assert re.search(r"^likelihood = <function .*: at step \d+ \(actions\[\d+\] = [0-4]\) its log-probabilities are "
                     r"not usable: " + words, str(e.value)), str(e.value)


def test_minus_inf_for_an_impossible_action_is_still_allowed():
    from ppl_publicself import inference, models

    lik = _heuristic()

    def no_backing_up(x, r=1.0):  # the episode never backs up (action 1)
        return torch.log_softmax(lik(x, r) + torch.tensor([0.0, -math.inf, 0.0, 0.0, 0.0]), -1)

    for eng in (inference.Enumeration(), inference.SIS(exact_states=0, particles=30, max_particles=30, draws=0)):
        post = inference.infer(_episode(), models.make("btom", likelihood=no_backing_up), eng)
        assert np.isfinite(post.p_apple).all()


def test_engines_take_numpy_integers_and_give_the_same_bits():
    from ppl_publicself import inference, models

    ep = _episode()
    spec = models.make("publicself", belief="probabilistic", likelihood="heuristic")
    py = dict(particles=40, islands=2, seed=3, draws=5, max_candidates=400, site_values=3, expand_factor=2,
              populations="shared")
    a = inference.infer(ep, spec, inference.SIS(exact_states=0, **py))
    b = inference.infer(ep, spec, inference.SIS(exact_states=0, **{k: (np.uint8(v) if k == "draws" else np.int64(v)) if isinstance(v, int) else v
                                                   for k, v in py.items()}))
    np.testing.assert_array_equal(a.p_intention, b.p_intention)
    np.testing.assert_array_equal(a.draws["intention"], b.draws["intention"])
    assert b.meta["settings"] == a.meta["settings"]
    assert all(type(v) is int for k, v in b.meta["settings"].items() if k in py and k != "populations")
    py = dict(particles=40, seed=3, draws=5, replicates=3, max_particles=80)
    a = inference.infer(ep, spec, inference.SIS(exact_states=0, **py))
    b = inference.infer(ep, spec, inference.SIS(exact_states=0, **{k: np.int64(v) for k, v in py.items()}))
    np.testing.assert_array_equal(a.p_intention, b.p_intention)
    assert all(type(v) is int for k, v in b.meta["settings"].items() if k in py)
    spec = models.make("btom", likelihood="heuristic")
    py = dict(max_states=10**6, draws=5, seed=2, candidate_factor=8)
    a = inference.infer(ep, spec, inference.Enumeration(**py))
    b = inference.infer(ep, spec, inference.Enumeration(**{k: np.int32(v) for k, v in py.items()}))
    np.testing.assert_array_equal(a.p_intention, b.p_intention)
    np.testing.assert_array_equal(a.draws["known"], b.draws["known"])


BAD_ENGINE_SETTINGS = [
    ("sis", "particles", True), ("sis", "particles", 50.0), ("sis", "particles", np.float64(50)), ("sis", "particles", 0),
    ("sis", "islands", True), ("sis", "islands", 51), ("sis", "seed", -1), ("sis", "seed", np.int64(-1)),
    ("sis", "seed", 2**64), ("sis", "seed", 1.5), ("sis", "seed", True), ("sis", "draws", -1), ("sis", "draws", 2.5),
    ("sis", "draws", False), ("sis", "max_candidates", 10), ("sis", "max_candidates", 500.0),
    ("sis", "site_values", 1), ("sis", "site_values", np.int64(1)), ("sis", "expand_factor", -1),
    ("sis", "expand_factor", 2.5), ("sis", "resample", "prior"), ("sis", "populations", "one"),
    ("sis", "replicates", 1), ("sis", "replicates", 2.0), ("sis", "target_error", 0.0), ("sis", "target_error", float("nan")),
    ("sis", "target_error", True), ("sis", "target_error", 0.7), ("sis", "target_error", "0.01"),
    ("sis", "max_particles", 10), ("sis", "candidate_factor", 0), ("sis", "candidate_factor", 2.5),
    ("sis", "candidate_factor", True),
    ("enumerate", "max_states", 0), ("enumerate", "max_states", True), ("enumerate", "max_states", 1e6),
    ("enumerate", "seed", -1), ("enumerate", "seed", "0"), ("enumerate", "draws", -1),
    ("enumerate", "candidate_factor", 0), ("enumerate", "candidate_factor", -2), ("enumerate", "candidate_factor", 1.5),
]


@pytest.mark.parametrize("engine, name, value", BAD_ENGINE_SETTINGS,
                         ids=[f"{e}-{n}={v!r}" for e, n, v in BAD_ENGINE_SETTINGS])
def test_engines_refuse_bools_floats_and_out_of_range_settings(engine, name, value):
    """Before any work, naming the setting (negative seeds and draws used to reach torch or
    numpy, a float seed gave torch's ``manual_seed expected a long``)."""
    from ppl_publicself import inference, models

    cls = inference.SIS if engine == "sis" else inference.Enumeration
    kw = {"particles": 50} if engine == "sis" else {}
    t0 = time.perf_counter()
    with pytest.raises(InputError) as e:
        inference.infer(_episode(), models.make("btom", likelihood="heuristic"), cls(**{**kw, name: value}))
    assert e.value.field == name and str(e.value).startswith(f"{name} = "), str(e.value)
    assert time.perf_counter() - t0 < 2


def test_the_largest_seed_torch_takes_is_taken():
    from ppl_publicself import inference, models

    post = inference.infer(_episode(), models.make("btom", likelihood="heuristic"),
                           inference.SIS(exact_states=0, particles=20, max_particles=20, seed=2**64 - 1, draws=2))
    assert np.isfinite(post.p_apple).all()


def test_other_public_numbers_and_arguments_are_checked():
    from ppl_publicself import inference, models
    from ppl_publicself.policies import BeliefActor, HeuristicLikelihood, RandomPolicy, evaluate

    for beta in (math.nan, math.inf, -1.0, True, "4"):
        with pytest.raises(InputError, match=r"^beta = "):
            HeuristicLikelihood(beta)
    x = torch.rand(4, 30)
    assert torch.equal(HeuristicLikelihood(np.float32(2.0))(x), HeuristicLikelihood(2.0)(x))
    for r in (math.nan, -0.5, False):
        with pytest.raises(InputError, match=r"^rationality = "):
            BeliefActor(_heuristic(), rationality=r)
    for kw, field in ((dict(seed=-1), "seed"), (dict(seed=0.5), "seed"), (dict(episodes=True), "--episodes"),
                      (dict(episodes=2.0), "--episodes")):
        with pytest.raises(InputError) as e:
            evaluate(RandomPolicy(), **{"episodes": 1, **kw})
        assert e.value.field == field
    ep = _episode()
    spec = models.make("btom", likelihood="heuristic")
    with pytest.raises(InputError, match=r"^engine = <class .*SIS'>: an engine instance"):
        inference.infer(ep, spec, inference.SIS)
    with pytest.raises(InputError, match=r"^model = 'btom': a model from models.make"):
        inference.infer(ep, "btom")
    with pytest.raises(InputError, match=r"^config = 'full': a WorldConfig"):
        models.make("btom", likelihood="heuristic", config="full")
    post = inference.infer(ep, spec)
    for z in (math.nan, -1.0, math.inf):
        with pytest.raises(InputError, match=r"^z = "):
            post.interval(z)
    lo, hi = post.interval(np.float64(3.0))
    assert (lo <= post.p_apple).all() and (post.p_apple <= hi).all()



# ---------------------------------------------------------------------- issue 24: the newer commands
def _strict_loads(text: str):
    """``json.loads`` that refuses the non-standard constants NaN, Infinity and -Infinity."""
    def refuse(name):
        raise ValueError(f"non-strict JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


NON_FINITE = [float("nan"), float("inf"), -float("inf"), np.float64("nan"), np.float32("-inf"), np.array([np.nan, 1.0]),
              torch.tensor(float("inf"))]


@pytest.mark.parametrize("value", NON_FINITE, ids=[repr(v).replace(" ", "") for v in NON_FINITE])
def test_write_json_writes_null_for_a_missing_number(tmp_path, value):
    """One rule in the one writer: reliability.json, fit.json and comparison.json all go through it."""
    path = tmp_path / "out.json"
    output.write_json(path, {"beta": value, "nested": [{"r": value}], "kept": 1.5, "n": 3, "name": "x"})
    got = _strict_loads(path.read_text())
    flat = got["beta"] if isinstance(got["beta"], list) else [got["beta"]]
    assert None in flat and got["nested"][0]["r"] in (None, [None, 1.0]) and got["kept"] == 1.5 and got["n"] == 3


def test_every_json_file_the_package_writes_goes_through_the_strict_writer():
    """No module writes JSON with ``json.dump``/``json.dumps`` of its own (which allow bare NaN)."""
    allowed = {"output.py": "the writer itself", "arviz.py": "a sorted-key text attribute, not a file",
               "stimuli.py": "a hash of an episode", "server.py": "a check that a value is JSON-able",
               "sessions.py": "a session event's data in the database (allow_nan=False) and a list in a CSV cell"}
    found = []
    for path in (REPO / "ppl_publicself").rglob("*.py"):
        for i, line in enumerate(path.read_text().splitlines(), 1):
            if re.search(r"\bjson\.dumps?\(", line) and path.name not in allowed:
                found.append(f"{path.name}:{i}")
    assert not found, found


FIT_BAD = [
    (["--learn", "p_detect", "--grid", "-5", "5", "3"], "p_detect takes only probabilities"),
    (["--learn", "p_detect", "--grid", "-1000000", "-1", "3"], "p_detect takes only probabilities"),
    (["--learn", "q_away", "--grid", "0", "2", "3"], "q_away takes only probabilities"),
    (["--learn", "p_apple", "--grid", "-0.5", "0.5", "3"], "p_apple takes only probabilities"),
    (["--learn", "rationality", "--grid", "-1000000", "-1", "3"], "rationality takes only"),
    (["--learn", "rationality", "--grid", "0", "5", "3"], "rationality takes only"),
    (["--out", ""], "--out = ''"),
    (["--out", "  "], "--out = '  '"),
]


@pytest.mark.parametrize("extra, words", FIT_BAD, ids=[" ".join(e) for e, _ in FIT_BAD])
def test_fit_refuses_impossible_grids_and_an_empty_out_before_any_work(tmp_path, capsys, monkeypatch, extra, words):
    from ppl_publicself import models

    monkeypatch.setattr(models, "fit", lambda *a, **k: pytest.fail("fit ran on a refused command line"))
    rc, err = _run_cli(capsys, ["fit", EPISODE, "--belief", "probabilistic", *extra])
    _assert_one_line_refusal(rc, err, words)


@pytest.mark.parametrize("episode, model", [("simple_pi_a", "publicself"), ("misleading_pi_p", "publicself"),
                                            ("simple_pi_a", "btom")])
def test_fit_of_an_episode_too_big_to_enumerate_is_one_line_before_any_allocation(capsys, episode, model):
    """The whole-episode program refuses an enumeration it cannot hold; the CLI says so in one
    line (not with the Pyro trace's shapes appended, and not with an allocator crash)."""
    rc, err = _run_cli(capsys, ["fit", episodes_dir() / f"{episode}.json", "--model", model,
                                "--belief", "probabilistic"])
    _assert_one_line_refusal(rc, err, "max_elements", "GB")
    assert "Trace Shapes" not in err


@pytest.mark.parametrize("text", ["publicself/", "btom/", "publicself/nonsense", "/deterministic"])
def test_compare_models_needs_a_belief_after_the_slash(text):
    from ppl_publicself.study.compare.variants import parse_variant

    with pytest.raises(InputError) as e:
        parse_variant(text)
    assert e.value.field == "--models" and e.value.value == text and "\n" not in str(e.value)
    assert parse_variant("publicself").belief == "deterministic"  # a model alone is still deterministic
    assert parse_variant("btom/probabilistic").belief == "probabilistic"


def test_compare_models_with_a_trailing_slash_exits_2(tmp_path, capsys):
    judgments = tmp_path / "j.csv"
    judgments.write_text("participant,episode,step,p_apple\np1,simple_pi_a,0,0.5\n")
    rc, err = _run_cli(capsys, ["compare", judgments, "--models", "publicself/", "--out", tmp_path / "cmp"])
    _assert_one_line_refusal(rc, err, "--models", "publicself/")


@pytest.mark.parametrize("name, factory, field", [
    (123, lambda target=None, config=None: None, "name"), ("", lambda **k: None, "name"),
    ("has space", lambda **k: None, "name"), (None, lambda **k: None, "name"), ("fine_name", 42, "factory"),
    ("fine_name", "not callable", "factory")])
def test_register_actor_policy_refuses_bad_names_and_factories(name, factory, field):
    from ppl_publicself.policies import actor_policy_names
    from ppl_publicself.policies.base import register_actor_policy

    before = actor_policy_names()
    with pytest.raises(InputError) as e:
        register_actor_policy(name, factory)
    assert e.value.field == field
    assert actor_policy_names() == before


def _random_json_value(rng: random.Random, depth: int = 0):
    """A random JSON value: the odd ones a hand-edited file holds."""
    pick = rng.randrange(12 if depth < 3 else 8)
    simple = [None, True, False, 0, -3, 2.5, float("nan"), "many", "", 10**12, [], {}]
    if pick < 8:
        return simple[rng.randrange(len(simple))]
    if pick < 10:
        return [_random_json_value(rng, depth + 1) for _ in range(rng.randrange(4))]
    keys = ["name", "n_steps", "x", "episodes", "practice"]
    return {rng.choice(keys): _random_json_value(rng, depth + 1) for _ in range(rng.randrange(4))}


def _random_manifest(rng: random.Random) -> dict:
    good = {"name": "a", "n_steps": 3}
    m = {"episodes": [dict(good)], "practice": {"name": "p", "n_steps": 2}}
    for _ in range(rng.randint(1, 3)):
        where = rng.randrange(5)
        if where == 0:
            m["episodes"] = _random_json_value(rng)
        elif where == 1 and isinstance(m.get("episodes"), list) and m["episodes"]:
            m["episodes"][0] = _random_json_value(rng)
        elif where == 2 and isinstance(m.get("episodes"), list) and m["episodes"] and isinstance(m["episodes"][0], dict):
            m["episodes"][0][rng.choice(["name", "n_steps"])] = _random_json_value(rng)
        elif where == 3:
            m["practice"] = _random_json_value(rng)
        else:
            m.pop(rng.choice(["episodes", "practice"]), None)
    return m


def test_fuzz_manifests_give_the_steps_or_one_input_error():
    """300 generated manifests: each gives well-formed steps or an InputError, never another error."""
    from ppl_publicself.study.stimuli import MAX_MANIFEST_STEPS, steps_by_episode

    rng = random.Random(24)
    refused = 0
    for _ in range(300):
        m = _random_manifest(rng)
        try:
            eps, practice = steps_by_episode(m)
        except InputError as e:
            refused += 1
            assert "\n" not in str(e) and e.field
            continue
        for n in [*eps.values(), *practice.values()]:
            assert type(n) is int and 1 <= n <= MAX_MANIFEST_STEPS
    assert refused > 100  # most of them are malformed


def test_fuzz_fit_grids_are_checked_against_the_learned_setting(capsys, monkeypatch):
    """100 generated ``fit --grid`` lines: exit 2 in one line, or a grid inside the setting's range."""
    from ppl_publicself.cli import inference as cli_inference

    ran = []
    monkeypatch.setattr(cli_inference, "_cmd_fit", lambda args: (cli_inference._check_fit_args(args), ran.append(args),
                                                                 0)[-1])
    rng = random.Random(7)
    lo_hi = {"rationality": (0.0, 1000.0), "p_detect": (0.0, 1.0), "q_away": (0.0, 1.0), "p_apple": (0.0, 1.0)}
    for _ in range(100):
        learn = rng.choice(list(lo_hi))
        grid = [rng.choice([-1e6, -5, -1, 0, 0.001, 0.5, 1, 2, 5, 999, 1000, 1e6]) for _ in range(2)] + [rng.choice([3, 2, 1])]
        rc, err = _run_cli(capsys, ["fit", EPISODE, "--belief", "probabilistic", "--learn", learn, "--grid", *grid])
        if rc == 0:
            low, high = lo_hi[learn]
            lo, hi, _ = ran[-1].grid
            assert low <= lo < hi <= high and (learn != "rationality" or lo > 0), (learn, grid)
        else:
            _assert_one_line_refusal(rc, err, "--grid")
