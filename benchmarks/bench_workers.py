"""Episodes per second of ``inference.infer_many`` against the worker count, with the plain
single-episode loop (``[infer(ep, spec, engine) for ep in episodes]``) as the baseline measured in
the same run.

    python benchmarks/bench_workers.py [--episodes 24] [--workers 1 2] [--repeats 3]

The episodes are the first ``--episodes`` of the seeded sweep set
(:func:`ppl_publicself.paper.episodes.sweep_episodes`: all three types, both shipped policies, a
seed rule, not a choice), with BToM and PublicSelf, probabilistic beliefs, SIS at its defaults
with 1,000 particles and no growth (``max_particles=1000``, so that each task's work is fixed).
The posteriors are checked to be the same bits in every mode. Every process (this one, each
worker) is warmed up first on one episode; a local cluster's start is timed separately and not
counted in the per-episode rates.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, report, table  # noqa: E402


def _jobs(n):
    from ppl_publicself import inference, models
    from ppl_publicself.paper.episodes import sweep_episodes

    eps = sweep_episodes(5)
    order = [eps[i] for i in np.random.default_rng(0).permutation(len(eps))[:n]]  # a seeded draw over the types
    engine = inference.SIS(particles=1000, max_particles=1000, draws=0, seed=0)
    return order, [models.make(p, belief="probabilistic") for p in ("btom", "publicself")], engine


def _run(eps, specs, engine, client=None):
    from ppl_publicself import inference

    t0 = time.perf_counter()
    if client is False:  # the plain loop
        posts = [inference.infer(ep, spec, engine) for spec in specs for ep in eps]
    else:
        posts = [p for spec in specs for p in inference.infer_many(eps, spec, engine, client=client, progress=False)]
    return time.perf_counter() - t0, posts


def _warm(eps, specs, engine):
    _run(eps, specs, engine, client=False)


def main(argv=None) -> None:
    import torch

    from ppl_publicself.parallel import cluster_client

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=24)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    eps, specs, engine = _jobs(args.episodes)
    steps = sum(len(e) for e in eps) * len(specs)
    times = {"loop": []}
    ref = None
    _run(eps[:2], specs, engine, client=False)  # warm-up: imports, the policy's weights, caches
    for _ in range(args.repeats):
        dt, posts = _run(eps, specs, engine, client=False)
        times["loop"].append(dt)
        ref = posts
    starts = {}
    for w in args.workers:
        t0 = time.perf_counter()
        with cluster_client(workers=w, quiet=True) as client:
            starts[w] = time.perf_counter() - t0
            client.run(_warm, eps[:1], specs, engine)  # the same warm-up on every worker
            times[w] = []
            for _ in range(args.repeats):
                dt, posts = _run(eps, specs, engine, client=client)
                times[w].append(dt)
                assert all(np.array_equal(a.p_apple, b.p_apple) and np.array_equal(a.se, b.se)
                           for a, b in zip(ref, posts)), "a worker's posterior differs from the loop's"
    base = statistics.median(times["loop"])
    rows = [["single-episode loop (this process)", "-", f"{len(ref) / base:.2f}", f"{1000 * base / steps:.1f}", "1.00",
             "-"]]
    for w in args.workers:
        m = statistics.median(times[w])
        rows.append(["infer_many, local cluster", str(w), f"{len(ref) / m:.2f}", f"{1000 * m / steps:.1f}",
                     f"{base / m:.2f}", f"{starts[w]:.1f}"])
    title = (f"{len(eps)} sweep episodes x BToM and PublicSelf ({len(ref)} runs, {steps:,} episode-steps), SIS 1,000 "
             f"particles, no growth; median of {args.repeats} runs; the posteriors are the same bits in every row; "
             f"{machine()}")
    report(__file__, title, table(rows, ["how", "workers", "episodes/s", "ms per episode-step", "speed-up vs loop",
                                         "cluster start (s)"]))


if __name__ == "__main__":
    main()
