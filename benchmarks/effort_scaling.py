"""Does more effort resolve a step? SIS's reported error against its particle count, on the sweep
runs that hold most of its flagged cells and, for contrast, on runs that the effort resolves.

    python benchmarks/effort_scaling.py [--particles 2000 8000 16000 32000 64000] [--seed 0]
        [--runs sweep_misleading_pi_a_100049:publicself ...] [--engine KEY=VALUE ...]

Each run is one pass of :class:`~ppl_publicself.inference.SIS` at a fixed particle count
(``target_error=None``: no growth), with the exact prefix that the adaptive effort gives a pass of
that size (``max(exact_states, exact_growth * particles)`` states; at the default particle count
the default ``exact_states``), probabilistic beliefs, rationality 1. For each run and particle count
it prints the median reported error over the steps, how many steps stay above the default
``target_error`` (0.02), and the wall time. Where the error falls as ``1 / sqrt(particles)``
(every quadrupling halves it), the adaptive effort (up to ``max_particles``) resolves the steps;
where it does not, more particles are not the way to an answer, and the steps stay flagged.
``--engine`` overrides SIS settings (Python literals, e.g. ``site_values=64``: every state expands a
large notice site into up to 64 of its values instead of 4); such a run writes its table to
``effort_scaling_probe.md``, never over the defaults' record. The runs are named
``EPISODE:PERSPECTIVE`` with the episodes of the sweep's seed rule
(:func:`~ppl_publicself.paper.episodes.sweep_episodes`); the default ones are the three that held
95 of the 131 flagged cells of ``benchmarks/results/sweep.md`` and two that the effort resolves.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import engine_settings, machine, report, table  # noqa: E402

#: the sweep's three most flagged runs, then two whose steps the adaptive effort resolves
DEFAULT_RUNS = ("sweep_misleading_pi_a_100049:publicself", "sweep_misleading_pi_a_100021:btom",
                "sweep_misleading_pi_a_100021:publicself", "sweep_simple_pi_a_100014:publicself",
                "sweep_blind_pi_a_100017:btom")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, nargs="+", default=[2000, 8000, 16000, 32000, 64000])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--runs", nargs="+", default=list(DEFAULT_RUNS), help="EPISODE:PERSPECTIVE of the sweep's episodes")
    ap.add_argument("--engine", nargs="*", default=[], help="SIS settings, KEY=VALUE (Python literals)")
    args = ap.parse_args()
    over = engine_settings(args.engine)

    import numpy as np
    import torch

    from ppl_publicself import inference, models
    from ppl_publicself.paper.episodes import SWEEP_START, sweep_episodes

    torch.set_num_threads(1)
    by_name = {e.meta["name"]: e for e in sweep_episodes(5, start=SWEEP_START)}
    default = inference.SIS(**over)  # the settings the passes share (an --engine exact_growth counts too)
    target = default.target_error
    rows, t_all = [], time.perf_counter()
    for run in args.runs:
        name, _, persp = run.partition(":")
        if name not in by_name or persp not in ("privateself", "btom", "publicself"):
            sys.exit(f"--runs: {run!r} is not EPISODE:PERSPECTIVE with an episode of the sweep "
                     f"({', '.join(sorted(by_name)[:3])}, ...) and a perspective (privateself, btom, publicself)")
        spec = models.make(persp, belief="probabilistic", rationality=1)
        first = None
        for n in args.particles:
            xs = default.exact_states if n <= default.particles else max(default.exact_states, default.exact_growth * n)
            t = time.perf_counter()
            # the scan's own settings win over --engine's (one pass at n particles, no growth)
            post = inference.infer(by_name[name], spec, inference.SIS(**{**over, **dict(
                particles=n, seed=args.seed, draws=0, target_error=None, exact_states=xs)}))
            wall = time.perf_counter() - t
            se = np.asarray(post.se)
            med = float(statistics.median(se.tolist()))
            first = med if first is None else first
            above = int((se > target).sum())
            # what 1 / sqrt(particles) from the first count predicts for this one
            pred = first * (args.particles[0] / n) ** 0.5
            rows.append([name, persp, f"{n:,}", f"{xs:,}", f"{med:.3f}", f"{pred:.3f}", f"{above} of {len(se)}",
                         f"{wall:.1f}", f"{1000 * wall / len(se):.0f}"])
            print(*rows[-1], flush=True)
    settings = f"settings {over}" if over else "settings default"
    report(__file__, f"SIS's reported error against particles, one pass each (no growth), seed {args.seed}, "
                     f"probabilistic beliefs, rationality 1, {settings}; {machine()}; {time.perf_counter() - t_all:.0f} s",
           table(rows, ["episode", "perspective", "particles", "exact prefix (states)", "median se",
                        "1/sqrt(particles) from the first", f"steps with se > {target}", "wall s", "ms/step"]),
           suffix="_probe" if over else "")


if __name__ == "__main__":
    main()
