"""The current tree against an earlier revision on a seeded distribution of episodes: the same
bits, and the CPU time per step of each.

    python benchmarks/bench_revision.py [--rev 84f4ac7] [--every 3] [--seeds 1] [--repeats 1]

The earlier package is exported with ``git archive REV ppl_publicself`` into a temporary folder.
Both revisions run the same cases *side by side*, one process each (so both see the same machine:
the same other load, the same memory bandwidth), each case on one torch thread, timed by its
process's CPU time, after one untimed run; with ``--repeats`` above 1 each case's smallest time
counts. Cases:

* SIS at its defaults (seeds ``0 .. --seeds - 1``), every perspective, probabilistic beliefs, on
  every ``--every``-th of the benchmark sweep's 30 full-world episodes
  (:func:`~ppl_publicself.paper.episodes.sweep_episodes`, a seed rule);
* exact enumeration on the six shipped episodes, every perspective, probabilistic beliefs (up to
  300,000 states; a run that does not fit counts by the time it took to find out) and
  deterministic ones.

It prints, per engine and perspective, the median CPU ms per step of each revision and their
ratio, and how many cases gave the same bits (every array of the posterior: P(intention), its errors,
what the beliefs hold, the state counts, the particles, the unresolved flags, the effective
replicates and the log-evidence).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import export_package, machine, report, table  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
PERSPECTIVES = ("privateself", "btom", "publicself")


def cases(every: int, seeds: int) -> list[list]:
    """The cases, as JSON-able lists ``[engine, source, episode, perspective, seed]``."""
    out = [["sis", "sweep", i, persp, s] for i in range(0, 30, every) for persp in PERSPECTIVES for s in range(seeds)]
    from ppl_publicself.paper.episodes import SHIPPED

    out += [[eng, "shipped", name, persp, 0] for name in SHIPPED for persp in PERSPECTIVES
            for eng in ("exact", "deterministic")]
    return out


def _digest(post) -> str:
    import numpy as np

    h = hashlib.sha256()
    for name in ("p_intention", "p_known", "p_kind_side", "se", "states", "particles", "unresolved", "log_evidence",
                 "islands_eff"):
        v = getattr(post, name, None)
        if v is not None:
            h.update(name.encode() + np.ascontiguousarray(np.asarray(v)).tobytes())
    return h.hexdigest()


def run_cases(path_in: str, path_out: str, repeats: int) -> None:
    """Run the cases of ``path_in`` with the package on ``PYTHONPATH``; write times and digests."""
    import warnings

    import torch

    warnings.filterwarnings("ignore")
    torch.set_num_threads(1)
    import ppl_publicself
    from ppl_publicself import inference, models
    from ppl_publicself.paper.episodes import shipped_episode, sweep_episodes

    root = Path(os.environ["PYTHONPATH"].split(os.pathsep)[0]).resolve()
    assert root in Path(ppl_publicself.__file__).resolve().parents, (ppl_publicself.__file__, root)
    sweep = sweep_episodes(5)
    # one untimed run first, so that no case pays for the first imports and allocations
    inference.infer(shipped_episode("simple_pi_a"), models.make("btom", belief="probabilistic"),
                    inference.SIS(seed=0, draws=0))
    res = []
    for eng, src, ep_key, persp, seed in json.loads(Path(path_in).read_text()):
        ep = sweep[ep_key] if src == "sweep" else shipped_episode(ep_key)
        belief = "deterministic" if eng == "deterministic" else "probabilistic"
        spec = models.make(persp, belief=belief)
        engine = inference.SIS(seed=seed, draws=0) if eng == "sis" else \
            inference.Enumeration(draws=0, max_states=300_000)
        best, digest = None, None
        for _ in range(repeats):
            t0 = time.process_time()
            try:
                d = _digest(inference.infer(ep, spec, engine))
            except inference.InferenceError as e:
                d = "error: " + hashlib.sha256(str(e).encode()).hexdigest()
            dt = time.process_time() - t0
            best = dt if best is None else min(best, dt)
            digest = d
        res.append({"s": best, "steps": len(ep.actions), "digest": digest})
    Path(path_out).write_text(json.dumps(res))


def summarise(todo: list, old: list, new: list) -> list[list[str]]:
    rows = []
    for eng in ("sis", "exact", "deterministic"):
        for persp in PERSPECTIVES:
            idx = [i for i, c in enumerate(todo) if c[0] == eng and c[3] == persp]
            if not idx:
                continue
            mo = statistics.median(1e3 * old[i]["s"] / old[i]["steps"] for i in idx)
            mn = statistics.median(1e3 * new[i]["s"] / new[i]["steps"] for i in idx)
            per = statistics.median(new[i]["s"] / old[i]["s"] for i in idx if old[i]["s"] > 0)
            same = sum(old[i]["digest"] == new[i]["digest"] for i in idx)
            rows.append([eng, persp, str(len(idx)), f"{mo:.1f}", f"{mn:.1f}", f"{mn / mo:.2f}", f"{per:.2f}",
                         f"{sum(old[i]['s'] for i in idx):.1f}", f"{sum(new[i]['s'] for i in idx):.1f}",
                         f"{same} of {len(idx)}"])
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rev", default="84f4ac7", help="the earlier revision (default: before the speed-ups of 2026-12-24)")
    ap.add_argument("--every", type=int, default=3, help="every N-th sweep episode (default 3: 10 of the 30)")
    ap.add_argument("--seeds", type=int, default=1, help="SIS seeds 0 .. N-1 per episode and perspective")
    ap.add_argument("--repeats", type=int, default=1, help="runs per case; the smallest CPU time counts")
    ap.add_argument("--_run", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args._run:
        run_cases(args._run[0], args._run[1], args.repeats)
        return
    for name in ("every", "seeds", "repeats"):
        if getattr(args, name) < 1:
            ap.error(f"--{name} must be at least 1 (got {getattr(args, name)})")
    import torch

    torch.set_num_threads(1)  # what the cases run on (the machine line says so)
    t_start = time.perf_counter()
    todo = cases(args.every, args.seeds)
    with tempfile.TemporaryDirectory() as tmp:
        old_root = export_package(args.rev, Path(tmp) / "old")
        (Path(tmp) / "cases.json").write_text(json.dumps(todo))
        procs = {}
        for label, root in (("old", old_root), ("new", ROOT)):
            env = {**os.environ, "PYTHONPATH": str(root)}
            procs[label] = subprocess.Popen(
                [sys.executable, __file__, "--repeats", str(args.repeats), "--_run", str(Path(tmp) / "cases.json"),
                 str(Path(tmp) / f"{label}.json")], env=env, cwd=tmp)
        for label, p in procs.items():
            if p.wait() != 0:
                sys.exit(f"the {label} revision's run failed (exit {p.returncode})")
        old = json.loads((Path(tmp) / "old.json").read_text())
        new = json.loads((Path(tmp) / "new.json").read_text())
    rows = summarise(todo, old, new)
    same = sum(o["digest"] == n["digest"] for o, n in zip(old, new))
    title = (f"The working tree against {args.rev}, side by side (one process each), CPU time per step; "
             f"{len(todo)} cases, {same} with the same bits; {machine()}; {time.perf_counter() - t_start:.0f} s")
    report(__file__, title, table(rows, ["engine", "perspective", "runs", f"median ms/step {args.rev}",
                                         "median ms/step now", "ratio of medians", "median ratio per run",
                                         f"CPU s {args.rev}", "CPU s now", "same bits"]))
    sys.exit(0 if same == len(todo) else 1)


if __name__ == "__main__":
    main()
