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

REPRODUCTION_PARTICLES = 40000  # the reproduction's SIS particles (ppl_publicself.paper.reproduce)

__all__ = ["main"]


def _cmd_scenario(args) -> int:
    from .world import WorldConfig, random_scenario

    sc = random_scenario(args.seed, WorldConfig())
    sc.save(args.out)
    print(f"wrote {args.out}: random scenario from seed {args.seed}")
    return 0


def _simulate(args):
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
    from .policies.actors import default_target, load_actor

    target = args.target or default_target(args.policy)
    policy = load_actor(args.policy, target=target, config=config)
    return rollout(policy, scenario, config, target=target, seed=seed, progress=True)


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


def _cmd_episodes(args) -> int:
    from .paper.episodes import SHIPPED, episodes_dir, meets, rollout_seed, search_all, shipped_episode

    if args.search:
        out = Path(args.out or episodes_dir())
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


def _cmd_reproduce(args) -> int:
    from .paper.reproduce import reproduce

    study = None
    study_csv = Path(__file__).parent / "paper" / "study.csv"
    if study_csv.is_file():
        import pandas as pd

        from .paper.study import study_table_md

        study = (study_table_md(pd.read_csv(study_csv).to_dict("records")) +
                 "\n\n(Shipped results of `publicself study --per-type 200`; see the README for the machine and time.)")
    res = reproduce(args.out, likelihood=args.likelihood, particles=args.particles, seed=args.seed, study_table=study)
    repro = [c for c in res["claims"] if c.get("kind", "reproduced") == "reproduced"]
    held = sum(c["holds"] for c in repro)
    print(f"wrote {args.out}/report.md, report.html, claims.json and figures/ in {res['wall_time_s']:.0f} s: "
          f"{held} of {len(repro)} reproduced claims hold (decided on 3-s.e. intervals)")
    for c in res["claims"]:
        tag = "" if c.get("kind", "reproduced") == "reproduced" else f"{c['kind']}: "
        print(f"  [{'holds' if c['holds'] else 'FAILS'}] {tag}{c['claim']} ({c['episode']}): {c['measured']}")
    return 0


def _cmd_study(args) -> int:
    from .paper.study import run_study, study_table_md

    res = run_study(args.per_type, particles=args.particles, seed=args.seed, out=args.out)
    print(study_table_md(res["rows"]))
    for r in res["retried"]:
        print(f"note: SIS lost every hypothesis on episode seed {r['seed']} ({r['perspective']}); {r['rerun']}")
    print(f"wrote {args.out}/study.csv, study_pairs.csv, study.png")
    return 0


def _cmd_demo(args) -> int:
    """The main job: the paper's reproduction on shipped defaults, plus a picture of the world."""
    from .paper.episodes import shipped_episode
    from .world import render

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    ep = shipped_episode("blind_pi_a")
    render.save_png(render.birds_eye(ep.config, ep.scenario, ep.poses[0]), out / "world.png")
    render_episode(ep, out / "blind_pi_a.gif")
    args.likelihood, args.particles = "pi_meta", REPRODUCTION_PARTICLES
    return _cmd_reproduce(args)


def _cmd_train(args) -> int:
    import torch

    from .policies.training import train

    if args.threads:
        torch.set_num_threads(args.threads)
    cmd = "publicself train " + " ".join(sys.argv[2:]) if sys.argv[1:2] == ["train"] else None
    summary = train(args.role, intention=args.intention, steps=args.steps, seed=args.seed, out=args.out,
                    n_envs=args.envs, command=cmd)
    print(f"wrote {summary['checkpoint']} and {summary['curve']}: {summary['steps']} steps in "
          f"{summary['wall_time_s']:.0f} s, success rate over the last 200 training episodes "
          f"{summary['final_success_rate']:.2f}")
    return 0


def _cmd_evaluate(args) -> int:
    import json

    from .policies.actors import default_target, load_actor
    from .policies.evaluate import evaluate

    if args.policy == "pi_meta" or args.policy == "heuristic":
        target = args.intention or "apple"
    else:
        target = args.intention or default_target(args.policy)
    policy = load_actor(args.policy, target=target)
    res = evaluate(policy, episodes=args.episodes, seed=args.seed, target=target, progress=not args.json)
    if args.json:
        print(json.dumps({k: res[k] for k in ("success_rate", "wrong_rate", "timeout_rate", "median_steps")}))
    else:
        print(f"{args.policy} (target {target}), {res['episodes']} random scenarios from seed {args.seed}")
        print(f"  success rate   {res['success_rate']:.3f}   ({target} touched first)")
        print(f"  wrong rate     {res['wrong_rate']:.3f}   (the other kind touched first)")
        print(f"  timeout rate   {res['timeout_rate']:.3f}   (no fruit within the step limit)")
        print(f"  median steps   {res['median_steps']:.1f}   (to the target, successful episodes)")
    return 0


def _cmd_infer(args) -> int:
    import numpy as np

    from . import inference, models
    from .world import Episode

    ep = Episode.load(args.episode)
    spec = models.make(args.model, belief=args.belief, likelihood=args.likelihood, rationality=args.rationality)
    if args.engine == "enumerate":
        engine = inference.Enumeration(seed=args.seed)
    else:
        if args.particles is None or args.particles < 1:
            raise InputError("--particles", args.particles, "SIS needs a whole number of particles >= 1 (e.g. --particles 1000)")
        engine = inference.SIS(particles=args.particles, islands=min(args.islands, args.particles), seed=args.seed)
    post = inference.infer(ep, spec, engine, progress=True)
    post.to_csv(args.out)
    se = post.mc_se
    extra = "" if args.engine == "enumerate" else f", Monte Carlo s.e. at most {np.nanmax(se):.3f}"
    print(f"wrote {args.out}: {len(post)} steps, final P(apple) = {post.p_apple[-1]:.3f}, "
          f"P(pear) = {post.p_pear[-1]:.3f} ({args.model}, {args.belief}, {args.engine}{extra})")
    if args.engine != "enumerate":
        bad = np.flatnonzero(~(se <= args.warn_se))
        if len(bad):
            print(f"warning: the Monte Carlo standard error exceeds {args.warn_se} at {len(bad)} of {len(post)} steps "
                  f"(largest {np.nanmax(se):.3f} at t = {int(np.nanargmax(se))}); rerun with more --particles "
                  "(or --engine enumerate where the state space is small) before trusting those steps", file=sys.stderr)
    return 0


def _cmd_plot(args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .inference import read_posterior_csv
    from .world.render import save_figure

    fig, ax = plt.subplots(figsize=(6.5, 3.2))
    for path in args.posterior:
        df = read_posterior_csv(path)
        name = Path(path).stem
        line, = ax.plot(df["t"], df["p_apple"], label=f"{name}: P(apple)")
        if "se" in df.columns and (df["se"].fillna(0) > 0).any():
            se = df["se"].fillna(0).to_numpy()
            ax.fill_between(df["t"], (df["p_apple"] - 3 * se).clip(0, 1), (df["p_apple"] + 3 * se).clip(0, 1),
                            color=line.get_color(), alpha=0.25, lw=0, label=f"{name}: +/- 3 MC s.e.")
        ax.plot(df["t"], df["p_pear"], ls="--", label=f"{name}: P(pear)")
    ax.set(xlabel="step t", ylabel="probability", ylim=(-0.02, 1.02))
    ax.legend(fontsize=7)
    fig.tight_layout()
    out = args.out or str(Path(args.posterior[0]).with_suffix(".png"))
    save_figure(fig, out, dpi=120)
    print(f"wrote {out}")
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
    s.add_argument("--policy", default="random", help="pi_a, pi_p, pi_meta, heuristic, random (default) or a .pt checkpoint")
    s.add_argument("--target", choices=["apple", "pear"], help="the actor's target kind (default: the policy's, else apple)")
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

    s = sub.add_parser("train", help="train pi_meta (meta) or an actor policy (actor) with PPO")
    s.add_argument("role", choices=["meta", "actor"])
    s.add_argument("--intention", choices=["apple", "pear"], default="apple", help="the actor's target (actor only)")
    s.add_argument("--steps", type=int, default=1_000_000)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--envs", type=int, default=8, help="parallel environments (default 8)")
    s.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    s.add_argument("--out", required=True, help="checkpoint .pt to write (a .curve.png goes next to it)")
    s.set_defaults(func=_cmd_train)

    s = sub.add_parser("evaluate", help="success, wrong-fruit and timeout rates of a policy on random scenarios")
    s.add_argument("policy", help="pi_meta, pi_a, pi_p, heuristic, random, or a checkpoint path")
    s.add_argument("--intention", choices=["apple", "pear"], help="target (default: the policy's own, apple for pi_meta)")
    s.add_argument("--episodes", type=int, default=500)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--json", action="store_true", help="print only one JSON object")
    s.set_defaults(func=_cmd_evaluate)

    s = sub.add_parser("infer", help="posterior over the intention, step by step, for an episode")
    s.add_argument("episode")
    s.add_argument("--model", choices=["privateself", "btom", "publicself"], default="publicself")
    s.add_argument("--belief", choices=["deterministic", "probabilistic"], default="deterministic")
    s.add_argument("--engine", choices=["enumerate", "sis"], default=None,
                   help="default: enumerate for deterministic beliefs, sis for probabilistic")
    s.add_argument("--particles", type=int, default=None, help="SIS particles (default 1000)")
    s.add_argument("--islands", type=int, default=1,
                   help="SIS: independent filters the particles are split into (default 1: one population, whose "
                        "standard error comes from its genealogy; k > 1: from the spread of k filters, less accurate)")
    s.add_argument("--warn-se", type=float, default=0.02,
                   help="SIS: warn when the Monte Carlo standard error of P(apple) exceeds this at some step (default 0.02)")
    s.add_argument("--likelihood", default="pi_meta", help="pi_meta (default), heuristic, or a pi_meta checkpoint")
    s.add_argument("--rationality", type=float, default=1.0)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--out", required=True, help="posterior CSV to write")
    s.set_defaults(func=_cmd_infer)

    s = sub.add_parser("plot", help="plot posterior CSVs (probability curves) to a PNG")
    s.add_argument("posterior", nargs="+")
    s.add_argument("--out", help="PNG to write (default: next to the first CSV)")
    s.set_defaults(func=_cmd_plot)

    s = sub.add_parser("episodes", help="check that the shipped episodes reproduce from their seeds, or --search anew")
    s.add_argument("--search", action="store_true", help="run the seed search and write the six episodes")
    s.add_argument("--out", help="with --search: folder to write to (default: the package's episodes/)")
    s.set_defaults(func=_cmd_episodes)

    s = sub.add_parser("reproduce", help="the paper's six episodes under every model: figures and a claims report")
    s.add_argument("--out", default="reproduction")
    s.add_argument("--likelihood", default="pi_meta")
    s.add_argument("--particles", type=int, default=REPRODUCTION_PARTICLES)
    s.add_argument("--seed", type=int, default=0)
    s.set_defaults(func=_cmd_reproduce)

    s = sub.add_parser("study", help="simulated-observer study: PublicSelf against BToM on random episodes")
    s.add_argument("--per-type", type=int, default=200)
    s.add_argument("--particles", type=int, default=2000)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--out", default="study")
    s.set_defaults(func=_cmd_study)

    s = sub.add_parser("demo", help="the main job on shipped defaults (the paper's reproduction)")
    s.add_argument("--out", default="demo_out")
    s.add_argument("--seed", type=int, default=0, help="seed of the SIS runs")
    s.set_defaults(func=_cmd_demo)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "command", None) == "infer":
        if args.engine is None:
            args.engine = "enumerate" if args.belief == "deterministic" else "sis"
        if args.engine == "sis" and args.particles is None:
            args.particles = 1000
    try:
        return args.func(args)
    except InputError as e:
        print(f"publicself {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
