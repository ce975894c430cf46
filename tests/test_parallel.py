"""Sweeps over processes and clusters (ppl_publicself.parallel): the same bytes whoever runs the
tasks, here, on a local cluster, or on a scheduler and workers started as separate processes
on 127.0.0.1 (stopped by the tests); a worker killed mid-sweep has its tasks run elsewhere."""

import contextlib
import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ppl_publicself.errors import InputError
from ppl_publicself.parallel import check_cluster, map_tasks

STUDY = ["study", "--per-type", "1", "--particles", "60"]  # about 10 s of work: 6 episodes, 2 beliefs, 2 models


def test_map_tasks_keeps_the_input_order_here_and_on_a_local_cluster():
    tasks = [(2, k) for k in range(12)]
    here = map_tasks(pow, tasks, star=True, progress=False)
    assert here == [2 ** k for k in range(12)]
    assert map_tasks(pow, tasks, star=True, workers=2, progress=False) == here


def test_on_done_sees_every_task_once_with_its_index_here_and_on_a_cluster():
    tasks = [(3, k) for k in range(9)]
    for kw in ({}, {"workers": 2}):
        seen = []
        out = map_tasks(pow, tasks, star=True, progress=False, on_done=lambda i, r: seen.append((i, r)), **kw)
        assert sorted(seen) == list(enumerate(out)) and out == [3 ** k for k in range(9)], kw


def test_a_task_that_raises_raises_its_own_error_here_and_on_a_cluster():
    with pytest.raises(ValueError, match="invalid literal"):
        map_tasks(int, ["1", "x", "3"], progress=False)
    with pytest.raises(ValueError, match="invalid literal"):
        map_tasks(int, ["1", "x", "3"], workers=1, progress=False, retries=0)


def test_cluster_settings_are_checked(tmp_path):
    with pytest.raises(InputError, match="not both"):
        check_cluster(2, "tcp://127.0.0.1:8786")
    for bad in (0, -1, 1000, 2.5, True):
        with pytest.raises(InputError, match="workers"):
            check_cluster(bad, None)
    with pytest.raises(InputError, match="no such file"):
        check_cluster(None, str(tmp_path / "nowhere.json"))
    assert check_cluster(None, "127.0.0.1:8786") == (None, "tcp://127.0.0.1:8786")
    assert check_cluster(3, None) == (3, None)


def test_the_cli_refuses_both_flags_and_an_unreachable_scheduler(tmp_path, capsys):
    from ppl_publicself.cli import main

    assert main(STUDY + ["--out", str(tmp_path / "a"), "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"]) == 2
    assert "not allowed with argument" in capsys.readouterr().err
    assert main(STUDY + ["--out", str(tmp_path / "b"), "--scheduler", str(tmp_path / "none.json")]) == 2
    err = capsys.readouterr().err
    assert "--scheduler = " in err and "no such file" in err and not (tmp_path / "b").exists()


def _digest(folder: Path) -> dict:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.glob("*.csv"))}


def _publicself(*args, **kw):
    return subprocess.run([sys.executable, "-m", "ppl_publicself.cli", *args], capture_output=True, text=True,
                          timeout=240, **kw)


@contextlib.contextmanager
def _cluster(tmp_path: Path, n_workers: int = 2):
    """A scheduler and ``n_workers`` single-thread workers (no nanny), each a process of its own on
    127.0.0.1; yields the scheduler file and the worker processes; everything is stopped on exit."""
    file = tmp_path / "scheduler.json"
    env = {**os.environ, "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                               "--port", "0", "--no-dashboard", "--scheduler-file", str(file)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)]
    try:
        deadline = time.monotonic() + 60
        while not file.is_file() or not file.read_text().strip():
            assert time.monotonic() < deadline, "the scheduler did not start within 60 s"
            time.sleep(0.2)
        workers = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", "--scheduler-file", str(file),
                                     "--host", "127.0.0.1", "--nthreads", "1", "--no-nanny", "--no-dashboard"],
                                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
                   for _ in range(n_workers)]
        procs += workers
        from distributed import Client

        with Client(scheduler_file=str(file), timeout="30s") as c:
            if n_workers:
                c.wait_for_workers(n_workers, timeout=90)
        yield file, workers
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    with _cluster(tmp_path_factory.mktemp("cluster")) as c:
        yield c


@pytest.fixture(scope="module")
def study_here(tmp_path_factory):
    out = tmp_path_factory.mktemp("study") / "here"
    res = _publicself(*STUDY, "--out", str(out))
    assert res.returncode == 0, res.stderr
    return _digest(out)


def test_study_gives_the_same_bytes_here_on_local_workers_and_on_a_cluster(tmp_path, cluster, study_here):
    one = _publicself(*STUDY, "--out", str(tmp_path / "one"), "--workers", "1")
    two = _publicself(*STUDY, "--out", str(tmp_path / "two"), "--workers", "2")
    assert one.returncode == 0 and two.returncode == 0, one.stderr + two.stderr
    assert "dask: 2 workers at tcp://127.0.0.1:" in two.stderr and "dashboard http://127.0.0.1:" in two.stderr
    file, _ = cluster
    far = _publicself(*STUDY, "--out", str(tmp_path / "far"), "--scheduler", str(file))
    by_address = _publicself(*STUDY, "--out", str(tmp_path / "addr"), "--scheduler", json.loads(file.read_text())["address"])
    assert far.returncode == 0 and by_address.returncode == 0, far.stderr + by_address.stderr
    assert set(study_here) == {"study.csv", "study_pairs.csv"}
    for name in ("one", "two", "far", "addr"):
        assert _digest(tmp_path / name) == study_here, name


def test_compare_gives_the_same_bytes_here_on_local_workers_and_on_a_cluster(tmp_path, cluster):
    syn = tmp_path / "syn.csv"
    made = _publicself("synthetic-judgments", "--model", "btom", "--belief", "deterministic", "--participants", "4",
                       "--seed", "2", "--out", str(syn))
    assert made.returncode == 0, made.stderr
    args = ["compare", str(syn), "--no-exclude", "--models", "privateself/probabilistic", "btom/deterministic",
            "--particles", "100", "--bootstrap", "20", "--splits", "5", "--grid", "rationality=1,2"]
    runs = {"here": [], "two": ["--workers", "2"], "far": ["--scheduler", str(cluster[0])]}
    for name, extra in runs.items():
        res = _publicself(*args, "--out", str(tmp_path / name), *extra)
        assert res.returncode == 0, res.stderr
    ref = _digest(tmp_path / "here")
    assert {"ranking.csv", "aligned.csv", "participants.csv", "exclusions.csv"} <= set(ref)
    for name in runs:
        assert _digest(tmp_path / name) == ref, name
        fit = json.loads((tmp_path / name / "fit.json").read_text())
        assert fit == json.loads((tmp_path / "here" / "fit.json").read_text())


def test_a_fit_profile_gives_the_same_numbers_here_and_on_a_cluster(tmp_path, cluster):
    from ppl_publicself import WorldConfig, random_scenario, rollout
    from ppl_publicself.policies import BeliefActor, HeuristicLikelihood

    cfg, lik = WorldConfig.small(), HeuristicLikelihood(4.0)
    paths = []
    for seed in range(2):
        target = ("apple", "pear")[seed]
        ep = rollout(BeliefActor(lik, target, cfg, rationality=2.0), random_scenario(seed, cfg), cfg, target=target,
                     seed=seed)
        paths.append(tmp_path / f"e{seed}.json")
        ep.save(paths[-1])
    args = ["fit", *map(str, paths), "--model", "privateself", "--belief", "deterministic", "--grid", "0.5", "4", "7"]
    outs = {}
    for name, extra in {"here": [], "two": ["--workers", "2"], "far": ["--scheduler", str(cluster[0])]}.items():
        res = _publicself(*args, "--out", str(tmp_path / f"{name}.json"), *extra)
        assert res.returncode == 0, res.stderr
        d = json.loads((tmp_path / f"{name}.json").read_text())
        d.pop("seconds")  # the fit's wall time, the one field that differs
        outs[name] = d
    assert len(outs["here"]["profile"]["log_likelihood"]) == 7
    assert outs["two"] == outs["here"] and outs["far"] == outs["here"]


def test_a_worker_killed_mid_sweep_leaves_the_same_bytes(tmp_path, study_here):
    with _cluster(tmp_path) as (file, workers):
        run = subprocess.Popen([sys.executable, "-m", "ppl_publicself.cli", *STUDY, "--out", str(tmp_path / "far"),
                                "--scheduler", str(file)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        from distributed import Client

        with Client(scheduler_file=str(file), timeout="30s") as c:
            deadline = time.monotonic() + 120
            # kill the first worker once it is running one of the study's inference tasks
            while not any(k.startswith("study-") for ks in c.processing().values() for k in ks):
                assert time.monotonic() < deadline and run.poll() is None, "the sweep never reached the workers"
                time.sleep(0.05)
            assert run.poll() is None  # mid-sweep
            os.kill(workers[0].pid, signal.SIGKILL)
            workers[0].wait(timeout=30)
        out, err = run.communicate(timeout=240)
    assert run.returncode == 0, err
    assert _digest(tmp_path / "far") == study_here


def test_infer_many_is_infer_in_input_order_here_and_on_a_cluster(cluster):
    import numpy as np
    from distributed import Client

    from ppl_publicself import inference, models
    from ppl_publicself.paper.episodes import SHIPPED, shipped_episode

    eps = [shipped_episode(n) for n in list(SHIPPED)[:3]]
    spec = models.make("btom", belief="probabilistic")
    engine = inference.SIS(exact_states=0, particles=60, seed=5, draws=0, max_particles=60)
    alone = [inference.infer(ep, spec, engine) for ep in eps]
    with Client(scheduler_file=str(cluster[0]), timeout="30s") as c:
        far = inference.infer_many(eps, spec, engine, client=c, progress=False)
    here = inference.infer_many(eps, spec, engine, progress=False)
    for a, h, f in zip(alone, here, far):
        for field in ("p_apple", "se", "log_evidence"):
            np.testing.assert_array_equal(getattr(a, field), getattr(h, field))
            np.testing.assert_array_equal(getattr(a, field), getattr(f, field))
        assert f.meta["episode"] == a.meta["episode"]


def test_ctrl_c_on_a_local_cluster_cancels_and_leaves_the_earlier_result(tmp_path):
    import shutil

    import psutil

    out = tmp_path / "study"
    first = _publicself(*STUDY, "--out", str(out))
    assert first.returncode == 0, first.stderr
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    # a larger study than the first (minutes of work), so that the interrupt surely lands in its sweep
    longer = ["study", "--per-type", "8", "--particles", "60"]
    # SIGINT back to its default in the child: a test runner's worker may ignore it, and a Python
    # started with SIGINT ignored never raises KeyboardInterrupt
    run = subprocess.Popen([sys.executable, "-m", "ppl_publicself.cli", *longer, "--out", str(out), "--workers", "2"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                           preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 120
        kids: list = []
        while len(kids) < 2:  # the two worker processes (and their nannies) are up
            assert time.monotonic() < deadline and run.poll() is None, "the local cluster never started"
            kids = [k for k in psutil.Process(run.pid).children(recursive=True)]
            time.sleep(0.2)
        time.sleep(3)  # into the sweep
        assert run.poll() is None
        run.send_signal(signal.SIGINT)
        _, err = run.communicate(timeout=60)
    finally:
        if run.poll() is None:
            run.kill()
    assert run.returncode == 130, err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".study")]  # no staging folder left
    gone, alive = psutil.wait_procs(kids, timeout=30)
    assert not alive, f"worker processes outlived the command: {alive}"
    shutil.rmtree(out)


def test_a_scheduler_without_workers_or_a_bad_scheduler_file_is_a_clear_error(tmp_path, capsys):
    from ppl_publicself.cli import main
    from ppl_publicself.parallel import _connect

    bad = tmp_path / "bad.json"
    bad.write_text("not json")
    assert main(STUDY + ["--out", str(tmp_path / "a"), "--scheduler", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "scheduler file" in err and len(err.strip().splitlines()) == 1
    with _cluster(tmp_path, n_workers=0) as (file, _):
        with pytest.raises(InputError, match="none joined within 2 s"):
            _connect(str(file), wait_s=2)
