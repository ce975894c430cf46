"""An observer unsure of the actor's view cone, on the blind episode: does the paper's figure-7
observation hold? (:mod:`ppl_publicself.paper.cone`)

    python benchmarks/cone_latent.py [--episode blind_pi_a]

Prior over the assumed cone's angle, stated before any run: 45, 90, 135, 180 degrees, equally
likely (the true cone is 90). Probabilistic BToM by exact enumeration; probabilistic PublicSelf
by SIS at its defaults, seeds 0-4 per angle, the error of the mixture the seeds' spread.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, report, table  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episode", default="blind_pi_a")
    args = ap.parse_args()
    import torch

    from ppl_publicself.paper.cone import FOVS, figure7

    torch.set_num_threads(1)
    t0 = time.perf_counter()
    r = figure7(args.episode)
    wall = time.perf_counter() - t0
    rows = []
    for who, label in (("btom", "BToM (exact)"), ("publicself", "PublicSelf (SIS, seeds 0-4)")):
        x = r[who]
        rows.append([label, f"{x['p_pear'][r['t_right']]:.3f}", f"{x['p_pear'][r['t_last']]:.3f}",
                     f"{x['p_pear'][-1]:.3f}", f"{x['se'].max():.3f}",
                     ", ".join(f"{f:g}: {w:.3f}" for f, w in zip(x["fovs"], x["p_fov"][-1]))])
    verdict = (f"BToM's rise of P(pear) from t_r to t_l on the 3-error intervals: {r['btom_rise']:.3f} (at the point "
               f"values {r['btom_rise_point']:.3f}; the claim needs >= 0.05). PublicSelf's largest drift with its "
               f"errors: {r['publicself_drift']:.3f} (point {r['publicself_drift_point']:.3f}; the claim needs <= "
               f"{r['band']:g}). The observation {'holds' if r['holds'] else 'does not hold'} "
               f"({'holds' if r['holds_at_point_values'] else 'does not hold'} at the point values).")
    report(__file__, f"{args.episode}: heads right at t_r={r['t_right']}, last witnessed t_l={r['t_last']}; cone prior "
           f"uniform over {', '.join(f'{f:g}' for f in FOVS)} degrees; {machine()}; {wall:.0f} s",
           table(rows, ["observer unsure of the cone", "P(pear) at t_r", "at t_l", "at the end", "largest error",
                        "P(angle) at the end"]), verdict)


if __name__ == "__main__":
    main()
