"""Shared helpers for the benchmark scripts: median timing, a plain-text table, and the results file."""

from __future__ import annotations

import datetime
import os
import platform
import statistics
import time
from pathlib import Path


def median_time(fn, repeats: int = 5, number: int = 1, warmup: int = 1) -> float:
    """Median over ``repeats`` runs of the seconds per call of ``fn`` (``number`` calls a run)."""
    for _ in range(warmup):
        fn()
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        runs.append((time.perf_counter() - t0) / number)
    return statistics.median(runs)


def export_package(rev: str, dest: Path) -> Path:
    """The package ``ppl_publicself`` of revision ``rev``, exported with ``git archive`` into the
    folder ``dest``; returns ``dest`` (put it first on ``PYTHONPATH`` to run that revision)."""
    import subprocess
    import tarfile

    root = Path(__file__).resolve().parent.parent
    tar = dest.parent / f"{dest.name}.tar"
    subprocess.run(["git", "-C", str(root), "archive", "-o", str(tar), rev, "ppl_publicself"], check=True)
    with tarfile.open(tar) as t:
        t.extractall(dest, filter="data")
    tar.unlink()
    return dest


def engine_settings(pairs: list[str], option: str = "--engine") -> dict:
    """``KEY=VALUE`` arguments (values Python literals, e.g. ``site_values=64``) as a dict of engine
    settings; a malformed one exits with a message naming the option, the argument and the fix."""
    import ast
    import sys

    out = {}
    for kv in pairs:
        key, eq, value = kv.partition("=")
        try:
            if not eq or not key:
                raise ValueError("no KEY=")
            out[key] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            sys.exit(f"{option}: {kv!r} is not KEY=VALUE with a Python literal value; write e.g. site_values=64 "
                     "or target_error=0.05")
    return out


def machine() -> str:
    import torch

    return (f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
            f"torch {torch.__version__}, {torch.get_num_threads()} torch threads")


def table(rows: list[list[str]], header: list[str]) -> str:
    widths = [max(len(str(r[i])) for r in [header] + rows) for i in range(len(header))]
    line = lambda r: "| " + " | ".join(str(c).ljust(w) for c, w in zip(r, widths)) + " |"  # noqa: E731
    return "\n".join([line(header), "|" + "|".join("-" * (w + 2) for w in widths) + "|"] + [line(r) for r in rows])


#: where every benchmark writes its latest table (``<script>.md``); ``tools/gen_docs.py`` copies them
#: into the generated blocks of README.md and docs/
RESULTS = Path(__file__).parent / "results"


def report(script: str, *parts: str, suffix: str = "") -> Path:
    """Print ``parts`` (a title line, tables) and write them to ``benchmarks/results/<script>.md``.

    ``script`` is the benchmark's file name (``__file__``), ``suffix`` tells apart the results of
    one script's modes (``<script><suffix>.md``); the file starts with a comment naming the script
    and the date, then holds the parts separated by blank lines."""
    name = Path(script).stem
    text = "\n\n".join(parts)
    print(text)
    RESULTS.mkdir(exist_ok=True)
    out = RESULTS / f"{name}{suffix}.md"
    stamp = datetime.date.today().isoformat()
    out.write_text(f"<!-- source: benchmarks/{name}.py; date: {stamp} -->\n"
                   f"{text}\n")
    print(f"wrote {out}")
    return out
