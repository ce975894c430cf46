"""World benchmark: environment steps per second and the cost of the views.

    python benchmarks/bench_world.py [--repeats 5]

Baseline: the bare pymunk work of one step (``substeps`` calls of ``Space.step`` on a space with
one circle, no walls), measured in the same run; ratios are against it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pymunk

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, median_time, report, table  # noqa: E402

from ppl_publicself.world import FruitFieldEnv, WorldConfig, random_scenario  # noqa: E402
from ppl_publicself.world import render  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--steps", type=int, default=400)
    args = ap.parse_args()
    cfg = WorldConfig()
    sc = random_scenario(0, cfg)

    space = pymunk.Space()
    body = pymunk.Body(1.0, float("inf"))
    space.add(body, pymunk.Circle(body, cfg.actor_radius))

    def bare():
        for _ in range(cfg.substeps):
            space.step(1.0 / cfg.substeps)

    env = FruitFieldEnv(config=cfg)
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 5, args.steps)

    def env_steps():
        env.reset(options={"scenario": sc})
        for a in actions:
            *_, term, trunc, _ = env.step(int(a))
            if term or trunc:
                env.reset(options={"scenario": sc})

    env.reset(options={"scenario": sc})
    sim = env.unwrapped.sim

    def physics_only():
        s = env.unwrapped.sim
        if s.done:
            env.reset(options={"scenario": sc})
            s = env.unwrapped.sim
        s.step(int(rng.integers(0, 4)))

    pose = sim.pose
    t_bare = median_time(bare, args.repeats, number=200)
    rows = [
        ["bare pymunk step (baseline)", t_bare],
        ["env.step (physics + views + info)", median_time(env_steps, args.repeats) / args.steps],
        ["physics step (Simulator.step)", median_time(physics_only, args.repeats, number=200)],
        ["first-person image (64 rays)", median_time(sim.observation, args.repeats, number=200)],
        ["visibility flags", median_time(sim.visibility, args.repeats, number=200)],
        ["bird's-eye render", median_time(lambda: render.birds_eye(cfg, sc, pose), args.repeats, number=10)],
        ["side-by-side frame (3 views)", median_time(lambda: render.frame(cfg, sc, pose, t=0), args.repeats, number=5)],
    ]
    out = [[name, f"{t * 1e3:.3f}", f"{1.0 / t:,.0f}", f"{t / t_bare:.1f}x"] for name, t in rows]
    report(__file__, f"World benchmark, median of {args.repeats} runs; {machine()}",
           table(out, ["operation", "ms per call", "calls per s", "vs baseline"]))


if __name__ == "__main__":
    main()
