"""SIS cost per episode-step against the particle count: how much of it is a fixed per-step
overhead (what running many episodes as one batch could at most save) and how much grows with
the particles.

    python benchmarks/bench_overhead.py [--episodes 8] [--particles 16 64 250 1000 2000 4000] [--repeats 2]

The episodes are a seeded draw of ``--episodes`` from the sweep set
(:func:`ppl_publicself.paper.episodes.sweep_episodes`: every type, both shipped policies, a seed
rule), each run with probabilistic BToM and PublicSelf, SIS at its defaults but with a fixed
population (``max_particles = particles``, no growth: each run's work is fixed), no draws, one
torch thread. For every particle count the table gives the median over the runs of each run's
ms per step (the best of ``--repeats`` timings), and its ratio to the smallest count's. At the
smallest count the populations hold a few states each, so its cost is nearly all per-step
overhead (Python, Pyro's handlers, many small tensor operations); ``fixed share`` is that
overhead over the cost at each count, an upper bound on what a batched engine could save there.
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


def main(argv=None) -> None:
    import torch

    from ppl_publicself import inference, models
    from ppl_publicself.paper.episodes import sweep_episodes

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--particles", type=int, nargs="+", default=[16, 64, 250, 1000, 2000, 4000])
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    eps = sweep_episodes(5)
    eps = [eps[i] for i in np.random.default_rng(0).permutation(len(eps))[: args.episodes]]
    specs = {p: models.make(p, belief="probabilistic") for p in ("btom", "publicself")}
    inference.infer(eps[0], specs["btom"], inference.SIS(particles=64, max_particles=64, draws=0))  # warm-up
    per = {}
    t_start = time.perf_counter()
    for n in sorted(args.particles):
        engine = inference.SIS(particles=n, max_particles=n, draws=0, seed=0)
        runs = []
        for spec in specs.values():
            for ep in eps:
                best = float("inf")
                for _ in range(args.repeats):
                    t0 = time.perf_counter()
                    inference.infer(ep, spec, engine)
                    best = min(best, time.perf_counter() - t0)
                runs.append(1000 * best / len(ep))
        per[n] = runs
    wall = time.perf_counter() - t_start
    base = statistics.median(per[min(per)])
    rows = []
    for n, runs in per.items():
        med = statistics.median(runs)
        rows.append([f"{n:,}", f"{med:.1f}", f"{np.percentile(runs, 90):.1f}", f"{med / base:.2f}",
                     f"{min(1.0, base / med):.0%}"])
    steps = sum(len(e) for e in eps)
    report(__file__, f"{len(eps)} sweep episodes ({steps} steps) x BToM and PublicSelf, probabilistic beliefs, SIS "
           f"defaults with a fixed population, best of {args.repeats}; {machine()}; {wall:.0f} s",
           table(rows, ["particles", "median ms per episode-step", "90th percentile", "ratio to the smallest",
                        "fixed share (at most what batching saves)"]))


if __name__ == "__main__":
    main()
