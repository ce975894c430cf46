"""Startup benchmark: how long ``publicself`` takes for commands that need neither torch nor Pyro.

    python benchmarks/bench_startup.py [--repeats 7]

Each command runs in a fresh process (wall clock from start to exit, one warm-up run discarded);
the table gives the median and 90th percentile, the ratio of the median to the baseline, the
median peak memory (RSS) and whether the command imported torch or Pyro (one extra run with
``PYTHONPROFILEIMPORTTIME``). Baseline: ``python -c pass``, the interpreter's own start, measured in
the same run. The posterior CSV that ``plot`` draws is written first by ``publicself infer`` on a
shipped episode (not timed).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, report, table  # noqa: E402

IMPORTS = re.compile(r"^import time:.*\|\s*(torch|pyro)(\.|$)", re.MULTILINE)


def _publicself() -> list[str]:
    """The console script beside this interpreter (what a user runs), else ``python -m ppl_publicself.cli``."""
    script = Path(sys.executable).with_name("publicself")
    if script.is_file():
        return [str(script)]
    found = shutil.which("publicself")
    return [found] if found else [sys.executable, "-m", "ppl_publicself.cli"]


def _run_once(argv: list[str]) -> tuple[float, float]:
    """Wall seconds and peak RSS (MB) of one run of ``argv``, which must succeed."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    seconds = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} exited with {proc.returncode}")
    return seconds, usage.ru_maxrss / 1024  # Linux reports kilobytes


def _heavy_imports(argv: list[str]) -> str:
    """Which of torch and Pyro a run of ``argv`` imported (``no`` for neither)."""
    env = {**os.environ, "PYTHONPROFILEIMPORTTIME": "1"}
    err = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env, check=True).stderr
    found = sorted({m[1] for m in IMPORTS.finditer(err)})
    return ", ".join(found) if found else "no"


def _measure(argv: list[str], repeats: int) -> tuple[float, float, float, str]:
    _run_once(argv)  # warm-up: the files into the page cache
    runs = [_run_once(argv) for _ in range(repeats)]
    seconds = [s for s, _ in runs]
    p90 = statistics.quantiles(seconds, n=10, method="inclusive")[8]
    return statistics.median(seconds), p90, statistics.median(m for _, m in runs), _heavy_imports(argv)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7, help="timed runs of each command (default 7)")
    args = ap.parse_args()
    cli = _publicself()
    # the package is not imported here: a child's peak RSS counts this process's memory from before its exec
    episode = Path(importlib.util.find_spec("ppl_publicself").origin).parent / "episodes" / "misleading_pi_a.json"
    with tempfile.TemporaryDirectory() as tmp:
        csv, png = Path(tmp) / "post.csv", Path(tmp) / "post.png"
        subprocess.run(cli + ["infer", str(episode), "--out", str(csv)],
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
        commands = [("python -c pass (baseline)", [sys.executable, "-c", "pass"]),
                    ("publicself --help", cli + ["--help"]),
                    ("publicself infer --help", cli + ["infer", "--help"]),
                    ("publicself plot post.csv", cli + ["plot", str(csv), "--out", str(png)])]
        results = [(name, *_measure(argv, args.repeats)) for name, argv in commands]
    base = results[0][1]  # machine() below imports torch: only after the runs
    rows = [[name, f"{med:.3f}", f"{p90:.3f}", f"{med / base:.1f}x", f"{rss:.0f}", heavy]
            for name, med, p90, rss, heavy in results]
    report(__file__, f"Startup benchmark, {args.repeats} runs of each command in a fresh process; {machine()}",
           table(rows, ["command", "median s", "p90 s", "vs baseline", "peak RSS MB", "imports torch/pyro"]))


if __name__ == "__main__":
    main()
