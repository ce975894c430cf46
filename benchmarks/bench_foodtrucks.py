"""Food-truck benchmark: Baker et al.'s (2017) 78 scenarios over the 20 rationalities, end to end.

    python benchmarks/bench_foodtrucks.py --data path/to/BToM [--repeats 3]

Rows: solving the belief-grid POMDP of one map (value iteration for the 343 desires, the cost a
sweep pays once per map and model), conditioning one scenario (its reachable beliefs and the
interpolated Q on its path), one (scenario, beta) on the shared exact engine, and the whole sweep of each
model over 78 scenarios x 20 betas. Ratios are against one BToM (scenario, beta) in this run.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, median_time, report, table  # noqa: E402

from ppl_publicself.worlds.foodtrucks.infer import final, sweep  # noqa: E402
from ppl_publicself.worlds.foodtrucks.model import make_foodtrucks  # noqa: E402
from ppl_publicself.worlds.foodtrucks import planning  # noqa: E402
from ppl_publicself.worlds.foodtrucks import BETAS, load  # noqa: E402

DEFAULT_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "baker2017"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(DEFAULT_DATA))
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    data = load(args.data)
    scen = data.scenarios
    campus = data.campuses[0]

    def solve_fresh():
        planning.solve.cache_clear()
        planning.solve(campus)

    spec = make_foodtrucks("btom")
    solve_fresh()
    m = spec.condition(scen[2])
    one = median_time(lambda: final(m, 2.5), args.repeats * 5)
    rows = [("BToM, one (scenario, beta)", one, 1.0)]
    t = median_time(lambda: spec.condition(scen[2]), args.repeats)
    rows.append(("condition one scenario (beliefs, Q on the path)", t, t / one))
    t = median_time(solve_fresh, args.repeats)
    rows.append(("solve one map's POMDP (343 desires, 50 sweeps)", t, t / one))
    for model in ("btom", "truebelief", "nocost", "publicself"):
        t = median_time(lambda: (planning.solve.cache_clear(), sweep(make_foodtrucks(model), scen, BETAS, progress=False)), args.repeats, warmup=0)
        rows.append((f"{model}: 78 scenarios x 20 betas (solves included)", t, t / one))
    report(__file__, f"Food trucks, median of {args.repeats} runs; {machine()}",
           table([[w, f"{s:.4f}", f"{r:.0f}"] for w, s, r in rows],
                 ["what", "seconds (median)", "x one BToM (scenario, beta)"]))


if __name__ == "__main__":
    main()
