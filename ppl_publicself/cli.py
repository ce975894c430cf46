"""The ``publicself`` command line.

::

    publicself scenario --seed 3 --out scenario.json
    publicself simulate --seed 3 --policy random --out episode.json
    publicself simulate --scenario scenario.json --policy random --seed 0 --out episode.json
    publicself simulate --scenario edited.json --actions episode.json --out counterfactual.json
    publicself render episode.json --out episode.gif
    publicself demo --out demo_out
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .errors import InputError

__all__ = ["main"]


def _cmd_scenario(args) -> int:
    from .world import WorldConfig, random_scenario

    sc = random_scenario(args.seed, WorldConfig())
    sc.save(args.out)
    print(f"wrote {args.out}: random scenario from seed {args.seed}")
    return 0


def _simulate(args):
    from .policies import get_actor_policy
    from .world import Episode, Scenario, WorldConfig, random_scenario, replay, rollout

    if args.actions is not None:
        if args.scenario is None:
            raise InputError("--scenario", None, "replaying --actions needs a --scenario to replay them in")
        source = Episode.load(args.actions)
        scenario = Scenario.load(args.scenario, source.config)
        return replay(scenario, source.actions, source.config, target=args.target or source.target,
                      policy=f"replay:{source.policy}", seed=source.seed)
    config = WorldConfig() if args.max_steps is None else WorldConfig(max_steps=args.max_steps)
    if args.scenario is not None:
        scenario = Scenario.load(args.scenario, config)
        seed = 0 if args.seed is None else args.seed
    elif args.seed is not None:
        scenario, seed = random_scenario(args.seed, config), args.seed
    else:
        raise InputError("--scenario/--seed", None, "give a scenario file with --scenario FILE or a random one with --seed N")
    policy = get_actor_policy(args.policy)
    return rollout(policy, scenario, config, target=args.target or "apple", seed=seed, progress=True)


def _cmd_simulate(args) -> int:
    ep = _simulate(args)
    ep.save(args.out)
    o = ep.outcome
    what = f"touched {o['touched_kind']} (fruit {o['touched']})" if o["terminated"] else "no fruit touched (step limit)"
    print(f"wrote {args.out}: {o['length']} steps, {what}, return {o['return']:.3f}")
    return 0


def render_episode(ep, out: str | Path, *, fps: float = 6.0, progress: bool = True) -> None:
    """Render an episode as a GIF of side-by-side frames (bird's-eye, actor, observer)."""
    from tqdm.auto import tqdm

    from .world import render

    poses, memory = ep.poses, ep.flags("memory")
    frames = [render.frame(ep.config, ep.scenario, poses[t], t=t, memory=memory[t])
              for t in tqdm(range(len(poses)), desc="render", unit="frame", disable=not progress, leave=False)]
    render.save_gif(frames, out, fps=fps)


def _cmd_render(args) -> int:
    from .world import Episode

    if args.fps <= 0:
        raise InputError("--fps", args.fps, "use a positive number of frames per second")
    suffix = Path(args.out).suffix.lower()
    if suffix not in (".gif", ".png"):
        raise InputError("--out", args.out, "write a .gif (all frames) or a .png (one frame, see --step)")
    ep = Episode.load(args.episode)
    if suffix == ".png":
        from .world import render

        t = len(ep) if args.step is None else args.step
        if not 0 <= t <= len(ep):
            raise InputError("--step", t, f"the episode has steps 0..{len(ep)}")
        render.save_png(render.frame(ep.config, ep.scenario, ep.poses[t], t=t, memory=ep.flags("memory")[t]), args.out)
    else:
        render_episode(ep, args.out, fps=args.fps)
    print(f"wrote {args.out}")
    return 0


def _cmd_demo(args) -> int:
    from .policies import RandomPolicy
    from .world import WorldConfig, random_scenario, render, rollout

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    config = WorldConfig()
    sc = random_scenario(args.seed, config)
    render.save_png(render.birds_eye(config, sc, (*sc.actor_xy, sc.heading)), out / "world.png")
    ep = rollout(RandomPolicy(), sc, config, seed=args.seed, progress=True)
    ep.save(out / "episode.json")
    render_episode(ep, out / "episode.gif")
    print(f"wrote {out}/world.png, {out}/episode.json ({len(ep)} steps) and {out}/episode.gif")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="publicself", description="Bayesian theory of mind for RL agents: the PublicSelf model.")
    from ._version import __version__

    p.add_argument("--version", action="version", version=f"ppl-publicself {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("scenario", help="write a random scenario file")
    s.add_argument("--seed", type=int, required=True)
    s.add_argument("--out", required=True)
    s.set_defaults(func=_cmd_scenario)

    s = sub.add_parser("simulate", help="roll out a policy, or replay recorded actions, and write an episode")
    s.add_argument("--scenario", help="scenario JSON file (default: a random one from --seed)")
    s.add_argument("--seed", type=int, help="seed of the random scenario and of the policy")
    s.add_argument("--policy", default="random", help="actor policy (default: random)")
    s.add_argument("--target", choices=["apple", "pear"], help="the actor's target kind (default: apple)")
    s.add_argument("--actions", help="episode file whose actions to replay in --scenario (a counterfactual)")
    s.add_argument("--max-steps", type=int, help="step limit (default: the world's, 200)")
    s.add_argument("--out", required=True, help="episode JSON to write")
    s.set_defaults(func=_cmd_simulate)

    s = sub.add_parser("render", help="render an episode as a GIF (or one frame as a PNG)")
    s.add_argument("episode")
    s.add_argument("--out", required=True)
    s.add_argument("--fps", type=float, default=6.0)
    s.add_argument("--step", type=int, help="for a .png: the step to draw (default: the last)")
    s.set_defaults(func=_cmd_render)

    s = sub.add_parser("demo", help="the main job on shipped defaults")
    s.add_argument("--out", default="demo_out")
    s.add_argument("--seed", type=int, default=0)
    s.set_defaults(func=_cmd_demo)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except InputError as e:
        print(f"publicself {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
