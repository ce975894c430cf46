"""Seed stability of SIS on the six shipped episodes: P(intention) over SIS seeds 0..9 at the
reproduction's particle count, against exact enumeration wherever it fits in memory.

    python benchmarks/seed_spread.py [--particles N (default: the reproduction's)] [--seeds 10] [--max-states 1000000 (0: no exact runs)]
        [--save spread.npz] [--workers N | --scheduler ADDRESS]

``--workers N`` runs the seeds on a local Dask cluster of N processes, ``--scheduler`` on an
existing one (:mod:`ppl_publicself.parallel`); the table is the same whoever runs the seeds.

For every episode and probabilistic model it prints the largest spread (max - min over seeds)
of P(apple) at any step, the largest reported Monte Carlo standard error, the largest spread in
units of the reported standard error (at steps where the spread exceeds 0.001), the range of the final P(apple), and the exact final
P(apple) with the largest |SIS - exact| over seeds and steps (or why exact could not run).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, report, table  # noqa: E402

from ppl_publicself import inference, models  # noqa: E402
from ppl_publicself.paper.episodes import SHIPPED, shipped_episode  # noqa: E402
from ppl_publicself.paper.reproduce import REPRODUCTION_PARTICLES  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, default=REPRODUCTION_PARTICLES)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--max-states", type=int, default=1_000_000)
    ap.add_argument("--episodes", nargs="*", default=None, help="shipped episodes to run (default: all six)")
    ap.add_argument("--models", nargs="*", default=["btom", "publicself"])
    ap.add_argument("--save", default=None, help="write every seed's P(apple) and s.e. to this .npz (for plot_seed_spread.py)")
    ap.add_argument("--workers", type=int, default=None, help="a local Dask cluster of this many processes")
    ap.add_argument("--scheduler", default=None, help="an existing Dask cluster's scheduler address or file")
    args = ap.parse_args()
    from ppl_publicself.parallel import client_for, map_tasks

    with client_for(args.workers, args.scheduler) as client:
        _spread(args, client, map_tasks)


def _spread(args, client, map_tasks) -> None:
    saved = {}
    torch.set_num_threads(1)
    rows = []
    t0 = time.perf_counter()
    for name in args.episodes or SHIPPED:
        ep = shipped_episode(name)
        for persp in args.models:
            spec = models.make(persp, belief="probabilistic")
            posts = map_tasks(inference.infer, [(ep, spec, inference.SIS(particles=args.particles, seed=s, draws=0))
                                                for s in range(args.seeds)], star=True, client=client,
                              desc=f"{name} {persp}", progress=client is not None)
            p = np.array([q.p_apple for q in posts])
            se = np.array([q.mc_se for q in posts])
            saved[f"{name}/{persp}/p"], saved[f"{name}/{persp}/se"] = p, se
            spread = p.max(0) - p.min(0)
            in_se = spread / np.maximum(se.max(0), 1e-12)
            in_se[spread < 1e-3] = 0.0  # far below any tolerance: not a test of the error bar
            try:
                if args.max_states == 0:
                    raise LookupError("not run (--max-states 0)")
                ex = inference.infer(ep, spec, inference.Enumeration(draws=0, max_states=args.max_states))
                exact = f"{ex.p_apple[-1]:.4f}"
                saved[f"{name}/{persp}/exact"] = ex.p_apple
                gap = f"{np.abs(p - ex.p_apple).max():.4f}"
            except inference.InferenceError as e:
                exact = "too big: " + str(e).split("needs ")[1].split(" states")[0] + " states"
                gap = ""
            except LookupError as e:
                exact, gap = str(e), ""
            if args.save:
                np.savez(args.save, **saved)
            rows.append([name, persp, f"{spread.max():.4f}", f"{se.max():.4f}", f"{in_se.max():.1f}",
                         f"{p[:, -1].min():.4f} to {p[:, -1].max():.4f}", exact, gap])
            print(rows[-1], flush=True)
    report(__file__, f"SIS seeds 0..{args.seeds - 1}, the default engine from {args.particles:,} particles, probabilistic mode, shipped pi_meta; "
           f"{machine()}; {time.perf_counter() - t0:.0f} s",
           table(rows, ["episode", "model", "max spread", "max s.e.", "max spread / s.e. (spread > 0.001)", "final P(apple) over seeds",
                        "exact final P(apple)", "max abs(SIS - exact)"]))


if __name__ == "__main__":
    main()
