"""Inference benchmark: milliseconds per step of probabilistic PublicSelf under SIS, against a
bare batched pi_meta forward over the same rows, and of deterministic PublicSelf (exact).

    python benchmarks/bench_inference.py [--repeats 5] [--likelihood pi_meta|heuristic|PATH]

The episode is the first seeded heuristic-actor rollout of at least 15 steps that stays inside
the observer's area throughout, so every step is a full model step (criterion, not hand-picked).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, median_time, table  # noqa: E402

from ppl_publicself import WorldConfig, inference, models, random_scenario, rollout  # noqa: E402
from ppl_publicself.policies import BeliefActor, HeuristicLikelihood, feature_dim, get_likelihood  # noqa: E402


def bench_episode():
    cfg = WorldConfig()
    for seed in range(2000):
        ep = rollout(BeliefActor(HeuristicLikelihood(2.0), "apple", cfg), random_scenario(seed, cfg), cfg, seed=seed)
        inside = ep.flags("observer_sees_actor")
        observed = (inside[:-1] & inside[1:]).sum()
        if observed >= 15 and observed == len(ep.actions):
            return ep
    raise RuntimeError("no episode met the criterion")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--likelihood", default="pi_meta")
    ap.add_argument("--particles", type=int, nargs="*", default=[100, 1000, 10000])
    args = ap.parse_args()
    torch.set_num_threads(1)
    lik = get_likelihood(args.likelihood)
    ep = bench_episode()
    T = len(ep.actions)
    inside = ep.flags("observer_sees_actor")
    n_obs = int((inside[:-1] & inside[1:]).sum())
    rows = []
    spec = models.make("publicself", belief="probabilistic", likelihood=lik)
    for n in args.particles:
        t_inf = median_time(lambda: inference.infer(ep, spec, inference.SIS(particles=n, seed=0, draws=0)),
                            args.repeats) / n_obs
        x = torch.randn(2 * n, feature_dim())
        t_bare = median_time(lambda: lik(x), args.repeats, number=20)
        rows.append([f"probabilistic, SIS, {n:,} particles", f"{t_inf * 1e3:.2f}", f"{t_bare * 1e3:.3f}",
                     f"{t_inf / t_bare:.1f}x"])
    n = 1000
    t_norej = median_time(lambda: inference.infer(ep, spec, inference.SIS(particles=n, seed=0, draws=0, rejuvenate=0)),
                          args.repeats) / n_obs
    x = torch.randn(2 * n, feature_dim())
    t_bare = median_time(lambda: lik(x), args.repeats, number=20)
    rows.append([f"probabilistic, SIS, {n:,} particles, no rejuvenation", f"{t_norej * 1e3:.2f}", f"{t_bare * 1e3:.3f}",
                 f"{t_norej / t_bare:.1f}x"])
    det = models.make("publicself", belief="deterministic", likelihood=lik)
    t_det = median_time(lambda: inference.infer(ep, det, inference.Enumeration(draws=0)), args.repeats) / n_obs
    x = torch.randn(2, feature_dim())
    t_bare = median_time(lambda: lik(x), args.repeats, number=200)
    rows.append(["deterministic, exact", f"{t_det * 1e3:.2f}", f"{t_bare * 1e3:.3f}", f"{t_det / t_bare:.1f}x"])
    print(f"PublicSelf inference on a {T}-step episode, every step seen by the observer, median of {args.repeats} runs, likelihood {lik!r}; {machine()}")
    print(table(rows, ["model / engine", "ms per step", "bare forward, ms (2 x particles rows)", "ratio"]))


if __name__ == "__main__":
    main()
