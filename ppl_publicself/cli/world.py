"""The world's commands: ``scenario``, ``simulate``, ``render`` and ``episodes``."""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from ..output import check_writable
from ._args import FPS_RANGE, MAX_STEPS, SEED, finite_number, whole_number


# ---------------------------------------------------------------------- scenario
def add_scenario(sub) -> None:
    s = sub.add_parser("scenario", help="write a random scenario file")
    s.add_argument("--seed", type=SEED, required=True, help="seed of the random scenario")
    s.add_argument("--out", required=True, help="scenario JSON to write")
    s.set_defaults(func=_cmd_scenario)


def _cmd_scenario(args) -> int:
    from ..world import WorldConfig, random_scenario

    check_writable(args.out, "--out")
    sc = random_scenario(args.seed, WorldConfig())
    sc.save(args.out)
    print(f"wrote {args.out}: random scenario from seed {args.seed}")
    return 0


# ---------------------------------------------------------------------- simulate
def add_simulate(sub) -> None:
    s = sub.add_parser("simulate", help="roll out a policy, or replay recorded actions, and write an episode")
    s.add_argument("--scenario", help="scenario JSON file (default: a random one from --seed)")
    s.add_argument("--seed", type=SEED, help="seed of the random scenario and of the policy")
    s.add_argument("--policy", default="random",
                   help="pi_a, pi_p, pi_meta, heuristic, random (default), a .pt checkpoint, or a stable-baselines3 "
                        ".zip model trained on this package's environment (trusted files only: loading a .zip "
                        "unpickles code), or legible: pi_a/pi_p acting to be understood (PublicSelf in the loop, "
                        "see --legibility)")
    s.add_argument("--legibility", type=finite_number(0.0, 1e6, "a weight >= 0"), default=None,
                   help="with --policy legible: the task log-probability traded per unit of the observer-attributed "
                        "P(true intention) (default 4; 0 acts as pi_a/pi_p)")
    s.add_argument("--intention", "--target", dest="target", choices=["apple", "pear"],
                   help="the actor's intention, the fruit kind it goes for (default: the policy's, else apple); "
                        "--target is the same option under its earlier name")
    s.add_argument("--actions", help="episode file whose actions to replay in --scenario (a counterfactual)")
    s.add_argument("--max-steps", type=whole_number(1, MAX_STEPS, "a step limit"),
                   help="step limit (default: the world's, 200)")
    s.add_argument("--out", required=True, help="episode JSON to write")
    s.set_defaults(func=_cmd_simulate)


def _simulate(args):
    from ..world import Episode, Scenario, WorldConfig, random_scenario, replay, rollout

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
    from ..policies.actors import default_target, load_actor

    target = args.target or default_target(args.policy)
    if args.legibility is not None and args.policy != "legible":
        raise InputError("--legibility", args.legibility, "it sets the weight of --policy legible; drop it or use "
                         "--policy legible")
    policy = load_actor(args.policy, target=target, config=config)
    if args.legibility is not None:
        policy.weight = args.legibility
    return rollout(policy, scenario, config, target=target, seed=seed, progress=True)


def _cmd_simulate(args) -> int:
    check_writable(args.out, "--out")
    ep = _simulate(args)
    ep.save(args.out)
    o = ep.outcome
    what = f"touched {o['touched_kind']} (fruit {o['touched']})" if o["terminated"] else "no fruit touched (step limit)"
    print(f"wrote {args.out}: {o['length']} steps, {what}, return {o['return']:.3f}")
    return 0


# ---------------------------------------------------------------------- render
def add_render(sub) -> None:
    s = sub.add_parser("render", help="render an episode as a GIF (or one frame as a PNG)")
    s.add_argument("episode", help="the episode JSON to draw")
    s.add_argument("--out", required=True, help="a .gif (every frame) or a .png (one frame, see --step) to write")
    s.add_argument("--fps", type=finite_number(*FPS_RANGE, f"frames per second from {FPS_RANGE[0]} to {FPS_RANGE[1]:g}"),
                   default=6.0, help="for a .gif: frames per second (default 6)")
    s.add_argument("--step", type=whole_number(0, MAX_STEPS, "a step number"),
                   help="for a .png: the step to draw (default: the last)")
    s.set_defaults(func=_cmd_render)


def render_episode(ep, out: str | Path, *, fps: float = 6.0, progress: bool = True) -> None:
    """Render an episode as a GIF of side-by-side frames (bird's-eye, actor, observer)."""
    from tqdm.auto import tqdm

    from ..world import render

    poses, memory = ep.poses, ep.flags("memory")
    frames = (render.frame(ep.config, ep.scenario, poses[t], t=t, memory=memory[t])
              for t in tqdm(range(len(poses)), desc="render", unit="frame", disable=not progress, leave=False))
    render.save_gif(frames, out, fps=fps)  # streamed: frames are drawn as the encoder takes them


def _cmd_render(args) -> int:
    from ..world import Episode

    suffix = Path(args.out).suffix.lower()
    if suffix not in (".gif", ".png"):
        raise InputError("--out", args.out, "write a .gif (all frames) or a .png (one frame, see --step)")
    check_writable(args.out, "--out")
    ep = Episode.load(args.episode)
    if suffix == ".png":
        from ..world import render

        t = len(ep) if args.step is None else args.step
        if not 0 <= t <= len(ep):
            raise InputError("--step", t, f"the episode has steps 0..{len(ep)}")
        render.save_png(render.frame(ep.config, ep.scenario, ep.poses[t], t=t, memory=ep.flags("memory")[t]), args.out)
    else:
        from . import render_episode as draw  # through the package, where a test may replace it

        draw(ep, args.out, fps=args.fps)
    print(f"wrote {args.out}")
    return 0


# ---------------------------------------------------------------------- episodes
def add_episodes(sub) -> None:
    s = sub.add_parser("episodes", help="check that the shipped episodes reproduce from their seeds, or --search anew")
    s.add_argument("--search", action="store_true", help="run the seed search and write the six episodes")
    s.add_argument("--out", help="with --search: folder to write to (default: the package's episodes/)")
    s.set_defaults(func=_cmd_episodes)


def _cmd_episodes(args) -> int:
    from ..paper.episodes import SHIPPED, episodes_dir, meets, rollout_seed, search_all, shipped_episode

    if args.search:
        out = Path(args.out or episodes_dir())
        for name in SHIPPED:  # before the search, not after it
            check_writable(out / f"{name}.json", "--out")
        found = search_all(progress=True)
        out.mkdir(parents=True, exist_ok=True)
        for name, ep in found.items():
            ep.save(out / f"{name}.json")
            print(f"{name}: seed {ep.seed}, {len(ep.actions)} steps -> {out / (name + '.json')}")
        return 0
    bad = 0
    for name, (kind, policy) in SHIPPED.items():
        ep = shipped_episode(name)
        again = rollout_seed(policy, ep.seed)
        same = again.actions == ep.actions and (again.poses == ep.poses).all()
        ok = same and meets(ep, kind)
        bad += not ok
        print(f"{name:16s} seed {ep.seed:5d}  {len(ep.actions):3d} steps  reproduced from its seed: "
              f"{'yes' if same else 'NO'}  meets the {kind} criterion: {'yes' if meets(ep, kind) else 'NO'}")
    return 1 if bad else 0
