"""Inference benchmark: milliseconds per step of probabilistic PublicSelf and BToM under SIS,
against a bare batched pi_meta forward over the same number of rows, and of exact inference.

    python benchmarks/bench_inference.py [--repeats 5] [--likelihood pi_meta|heuristic|PATH]

The episode is the first seeded heuristic-actor rollout of at least 15 steps that stays inside
the observer's area throughout, so every step is a full model step (criterion, not hand-picked).
Per-step cost is measured on the whole episode and on its first half: a filter's cost per step
does not grow with the episode's length.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, median_time, report, table  # noqa: E402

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
    rows = []
    bare = {}

    def bare_ms(n_rows):
        if n_rows not in bare:
            x = torch.randn(n_rows, feature_dim())
            bare[n_rows] = median_time(lambda: lik(x), args.repeats, number=20)
        return bare[n_rows]

    for persp in ("publicself", "btom"):
        spec = models.make(persp, belief="probabilistic", likelihood=lik)
        for n in args.particles:
            t_inf = median_time(lambda: inference.infer(ep, spec, inference.SIS(particles=n, seed=0, draws=0)),
                                args.repeats) / T
            t_b = bare_ms(2 * n)
            rows.append([f"{persp}, probabilistic, SIS, {n:,} particles (one population)", f"{t_inf * 1e3:.2f}",
                         f"{t_b * 1e3:.3f}", f"{t_inf / t_b:.1f}x"])
    spec = models.make("publicself", belief="probabilistic", likelihood=lik)
    half = ep.prefix(T // 2)
    t_half = median_time(lambda: inference.infer(half, spec, inference.SIS(particles=1000, seed=0, draws=0)),
                         args.repeats) / (T // 2)
    rows.append([f"publicself, probabilistic, SIS, 1,000 particles, first {T // 2} steps only", f"{t_half * 1e3:.2f}",
                 f"{bare_ms(2000) * 1e3:.3f}", f"{t_half / bare_ms(2000):.1f}x"])
    from ppl_publicself.paper.episodes import shipped_episode

    long = shipped_episode("misleading_pi_p")
    TL = len(long.actions)
    for ep_l, label in ((long, f"all {TL} steps"), (long.prefix(TL // 2), f"first {TL // 2} steps")):
        n_l = len(ep_l.actions)
        t_l = median_time(lambda: inference.infer(ep_l, spec, inference.SIS(particles=1000, seed=0, draws=0)),
                          args.repeats) / n_l
        rows.append([f"publicself, probabilistic, SIS, 1,000 particles, misleading_pi_p, {label}", f"{t_l * 1e3:.2f}",
                     f"{bare_ms(2000) * 1e3:.3f}", f"{t_l / bare_ms(2000):.1f}x"])
    t_one = median_time(lambda: inference.infer(ep, spec, inference.SIS(particles=1000, islands=4, seed=0, draws=0,
                                                                              populations="shared")),
                        args.repeats) / T
    rows.append(["publicself, probabilistic, SIS, 1,000 particles, shared population, 4 islands of 250", f"{t_one * 1e3:.2f}",
                 f"{bare_ms(2000) * 1e3:.3f}", f"{t_one / bare_ms(2000):.1f}x"])
    det = models.make("publicself", belief="deterministic", likelihood=lik)
    t_det = median_time(lambda: inference.infer(ep, det, inference.Enumeration(draws=0)), args.repeats) / T
    rows.append(["publicself, deterministic, exact", f"{t_det * 1e3:.2f}", f"{bare_ms(2) * 1e3:.3f}",
                 f"{t_det / bare_ms(2):.1f}x"])
    t_ex = median_time(lambda: inference.infer(ep, spec, inference.Enumeration(draws=0)), 1) / T
    post = inference.infer(ep, spec, inference.Enumeration(draws=0))
    rows.append([f"publicself, probabilistic, exact ({int(post.n_states.max()):,} states at most)", f"{t_ex * 1e3:.2f}",
                 "", ""])
    report(__file__, f"Inference on a {T}-step episode, every step seen by the observer, median of {args.repeats} runs, "
           f"likelihood {lik!r}; {machine()}",
           table(rows, ["model / engine", "ms per step", "bare forward, ms (2 x particles rows)", "ratio"]))


if __name__ == "__main__":
    main()
