"""The legible actor against pi_a/pi_p over seeded random scenarios: the observer's P(true
intention) at 25% and 50% of the episode, and the cost in actions and return.

    python benchmarks/legible.py [--scenarios 100] [--weights 4 16] [--save legible.json]

Scenario seeds 0..N-1, apple target on even seeds (base ``pi_a``), pear on odd ones (``pi_p``); the
legible actor (:class:`ppl_publicself.policies.legible.LegibleActor`, PublicSelf deterministic,
exact, one action ahead) on the same base and policy seed; judged by deterministic BToM (exact).
Intervals: 95% percentile bootstrap over the scenarios (2,000 resamples, seeded); the difference is
paired by scenario. "seen": the scenarios where the observer sees either actor at some step.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, report, table  # noqa: E402


def _fmt(v):
    return f"{v[0]:.3f} [{v[1]:.3f}, {v[2]:.3f}]"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", type=int, default=100)
    ap.add_argument("--weights", type=float, nargs="*", default=[4.0, 16.0])
    ap.add_argument("--save", default=None)
    args = ap.parse_args()
    import torch

    from ppl_publicself.paper.legible import legibility_study, summarise

    torch.set_num_threads(1)
    rows, runs = [], {}
    t0 = time.perf_counter()
    for w in args.weights:
        r = legibility_study(range(args.scenarios), weight=w)
        runs[w] = r
        for s in summarise(r):
            rows.append([f"{w:g}", s["scenarios"], str(s["n"]), s["measure"], _fmt(s["base"]), _fmt(s["legible"]),
                         _fmt(s["difference"])])
    wall = time.perf_counter() - t0
    se = max(r["se_probabilistic"] for rs in runs.values() for r in rs)
    n_sis = sum(r["se_probabilistic"] > 0 for rs in runs.values() for r in rs)
    if args.save:
        Path(args.save).write_text(json.dumps({str(k): v for k, v in runs.items()}))
    report(__file__, f"{args.scenarios} seeded random scenarios (seeds 0..{args.scenarios - 1}), legible weights "
           f"{', '.join(f'{w:g}' for w in args.weights)}; {machine()}; {wall:.0f} s. Judges: deterministic BToM "
           f"(exact; with equal cones the very number the actor optimises, an identity) and probabilistic BToM "
           f"(`*_probabilistic`, not optimised by the actor; exact, or SIS on {n_sis} episodes, largest error "
           f"{se:.3f})",
           table(rows, ["weight", "scenarios", "n", "measure", "pi_a/pi_p", "legible", "legible - pi_a/pi_p"]))


if __name__ == "__main__":
    main()
