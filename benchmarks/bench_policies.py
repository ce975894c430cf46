"""Policy benchmark: pi_meta throughput (rows per second) by batch size.

    python benchmarks/bench_policies.py [--repeats 5]

For each batch size: phi features from raw beliefs, the pi_meta log-probabilities (as the engines
call them: the network over blocks of rows), the same network in one pass over all rows (what
``log_probs`` did before the blocks; the same bits), and the heuristic likelihood. Baseline: the
bare matrix products of pi_meta's layers (no activation, no normalisation) on the same rows,
measured in the same run.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, median_time, report, table  # noqa: E402

from ppl_publicself.policies import HeuristicLikelihood, MetaLikelihood, networks, phi  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    lik, heur = MetaLikelihood(), HeuristicLikelihood()
    Ws = [m.weight for m in list(lik.net.policy_net) + [lik.net.action_net] if isinstance(m, torch.nn.Linear)]
    rows = []
    for n in (1, 100, 10_000, 100_000, 400_000):
        g = torch.Generator().manual_seed(0)
        pose = torch.rand(n, 3, generator=g) * torch.tensor([25.0, 7.0, 6.28])
        vel = torch.randn(n, 2, generator=g)
        xy = torch.rand(n, 4, 2, generator=g) * torch.tensor([25.0, 7.0])
        known = torch.rand(n, 4, generator=g) < 0.5
        kinds = torch.tensor([0, 0, 1, 1])
        f = phi(pose, vel, (xy, kinds, known), 0)
        number = max(1, 20_000 // n)

        def bare():
            h = f
            for W in Ws:
                h = h @ W.T
            return h

        def one_pass():  # the same call with a block as large as the batch
            networks._BLOCK_ROWS, block = n, networks._BLOCK_ROWS
            try:
                return lik(f)
            finally:
                networks._BLOCK_ROWS = block

        t_bare = median_time(bare, args.repeats, number=number)
        t_one = median_time(one_pass, args.repeats, number=number)
        t_meta = median_time(lambda: lik(f), args.repeats, number=number)
        t_phi = median_time(lambda: phi(pose, vel, (xy, kinds, known), 0), args.repeats, number=number)
        t_heur = median_time(lambda: heur(f), args.repeats, number=number)
        rows.append([f"{n:,}", f"{n / t_meta:,.0f}", f"{n / t_one:,.0f}", f"{t_one / t_meta:.2f}x", f"{n / t_phi:,.0f}",
                     f"{n / t_heur:,.0f}", f"{n / t_bare:,.0f}", f"{t_meta / t_bare:.1f}x"])
    report(__file__, f"pi_meta throughput, rows per second, median of {args.repeats} runs; {machine()}",
           table(rows, ["batch", "pi_meta log-probs", "one pass over all rows", "blocks vs one pass", "phi features",
                        "heuristic", "bare matmuls (baseline)", "pi_meta vs baseline"]))


if __name__ == "__main__":
    main()
