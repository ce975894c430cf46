"""The ``publicself`` command line.

::

    publicself scenario --seed 3 --out scenario.json
    publicself simulate --seed 3 --policy random --out episode.json
    publicself simulate --scenario scenario.json --policy random --seed 0 --out episode.json
    publicself simulate --scenario edited.json --actions episode.json --out counterfactual.json
    publicself simulate --seed 3 --policy model.zip --out episode.json     # a stable-baselines3 model
    publicself import-policy model.zip --out policy.pt
    publicself render episode.json --out episode.gif
    publicself demo --out demo_out
    publicself experiment build --out site                 # the paper's human study (section 5)
    publicself experiment serve site --db study.sqlite --port 8000
    publicself experiment export --db study.sqlite --out judgments.csv
    publicself synthetic-judgments --model btom --rationality 2 --participants 20 --seed 0 --out synthetic.csv
    publicself compare synthetic.csv --out comparison --fit
    publicself interpret figure1 --step 8 --utterance "you can get this" --referents apple pear
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from .errors import InputError
from .output import check_folder_writable, check_writable

REPRODUCTION_PARTICLES = 1000  # the reproduction's starting SIS particles (ppl_publicself.paper.reproduce)

#: bounds of the command-line arguments, checked before any work (exit code 2 outside them)
SEED_MAX = 2**32 - 1  # numpy's seeds are 0 <= seed < 2**32
MAX_PARTICLES = 10_000_000  # SIS particles: a documented ceiling (1e9 ended in an allocator error), not a measured limit
MAX_STEPS = 100_000  # simulate --max-steps: every step is kept in the episode file
MAX_TRAIN_STEPS = 10**10
MAX_ENVS = 1024  # train --envs (ppl_publicself.policies.training.MAX_ENVS)
MAX_THREADS = 1024
MAX_EPISODES = 10_000_000  # evaluate --episodes
MAX_PER_TYPE = 10_000  # study --per-type (ppl_publicself.paper.study.MAX_PER_TYPE)
FPS_RANGE = (0.1, 100.0)  # render --fps: a GIF stores frame times in 1/100 s up to 655 s
MAX_RATIONALITY = 1000.0

#: what ``publicself demo`` writes into its folder; an earlier demo folder holding only these is replaced
DEMO_FILES = ("world.png", "blind_pi_a.gif", "report.md", "report.html", "claims.json", "figures", "posteriors")

__all__ = ["main", "build_parser"]


def whole_number(lo: int, hi: int, what: str):
    """An argparse ``type=``: a whole number ``lo <= n <= hi``, else a message naming the value and the range."""
    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"= {text!r}: not a whole number; use {what} from {lo:,} to {hi:,}") from None
        if not lo <= n <= hi:
            raise argparse.ArgumentTypeError(f"= {text!r}: out of range; use {what} from {lo:,} to {hi:,}")
        return n

    parse.__name__ = "whole number"
    return parse


def finite_number(lo: float, hi: float, what: str, *, above: bool = False):
    """An argparse ``type=``: a finite number in ``[lo, hi]`` (``(lo, hi]`` with ``above``); NaN and
    infinities are refused."""
    def parse(text: str) -> float:
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"= {text!r}: not a number; use {what}") from None
        if not math.isfinite(x):
            raise argparse.ArgumentTypeError(f"= {text!r}: not a finite number; use {what}")
        if not (lo < x <= hi if above else lo <= x <= hi):
            raise argparse.ArgumentTypeError(f"= {text!r}: out of range; use {what}")
        return x

    parse.__name__ = "number"
    return parse


SEED = whole_number(0, SEED_MAX, "a seed")
PARTICLES = whole_number(1, MAX_PARTICLES, "a number of particles")


class ArgumentRefused(Exception):
    """argparse refused the command line; ``prog`` is the (sub)command and ``message`` argparse's words."""

    def __init__(self, prog: str, message: str):
        super().__init__(message)
        self.prog, self.message = prog, message


class _Parser(argparse.ArgumentParser):
    """argparse, but a refused command line raises :class:`ArgumentRefused` (main prints one line)."""

    def error(self, message: str):
        raise ArgumentRefused(self.prog, message)

    def _get_values(self, action, arg_strings):
        """argparse drops a value ``--`` (``--seed=--``) and then passes an empty list on,
        unchecked; refuse it like any other bad value."""
        if action.option_strings and action.nargs is None and arg_strings == ["--"]:
            raise argparse.ArgumentError(action, "= '--': expected a value")
        return super()._get_values(action, arg_strings)


def _argument_message(message: str) -> str:
    """argparse's ``argument --seed: = '-1': ...`` as ``--seed = '-1': ...`` (one line)."""
    if message.startswith("argument "):
        flag, _, rest = message[len("argument "):].partition(": ")
        message = f"{flag} {rest}" if rest.startswith("= ") else f"{flag}: {rest}"
    return " ".join(message.split())


def _cmd_scenario(args) -> int:
    from .world import WorldConfig, random_scenario

    check_writable(args.out, "--out")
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
    check_writable(args.out, "--out")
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
    frames = (render.frame(ep.config, ep.scenario, poses[t], t=t, memory=memory[t])
              for t in tqdm(range(len(poses)), desc="render", unit="frame", disable=not progress, leave=False))
    render.save_gif(frames, out, fps=fps)  # streamed: frames are drawn as the encoder takes them


def _cmd_render(args) -> int:
    from .world import Episode

    suffix = Path(args.out).suffix.lower()
    if suffix not in (".gif", ".png"):
        raise InputError("--out", args.out, "write a .gif (all frames) or a .png (one frame, see --step)")
    check_writable(args.out, "--out")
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


def _study_table() -> str | None:
    """The shipped study's table (Markdown) for the report, if the package ships ``study.csv``."""
    study_csv = Path(__file__).parent / "paper" / "study.csv"
    if not study_csv.is_file():
        return None
    import pandas as pd

    from .paper.study import study_table_md

    return (study_table_md(pd.read_csv(study_csv).to_dict("records")) +
            "\n\n(Shipped results of `publicself study --per-type 200`; see the README for the machine and time.)")


def _print_reproduction(res, out) -> None:
    """What ``reproduce`` and ``demo`` print: the files and every claim's verdict."""
    repro = [c for c in res["claims"] if c.get("kind", "reproduced") == "reproduced"]
    held = sum(c["holds"] for c in repro)
    print(f"wrote {out}/report.md, report.html, claims.json and figures/ in {res['wall_time_s']:.0f} s: "
          f"{held} of {len(repro)} reproduced claims hold (decided on 3-s.e. intervals)")
    for c in res["claims"]:
        tag = "" if c.get("kind", "reproduced") == "reproduced" else f"{c['kind']}: "
        print(f"  [{'holds' if c['holds'] else 'FAILS'}] {tag}{c['claim']} ({c['episode']}): {c['measured']}")


def _cmd_reproduce(args) -> int:
    from .paper.reproduce import REPRODUCTION_FILES, reproduce

    check_folder_writable(args.out, "--out", known=REPRODUCTION_FILES)
    res = reproduce(args.out, likelihood=args.likelihood, particles=args.particles, seed=args.seed,
                    study_table=_study_table())
    _print_reproduction(res, args.out)
    return 0


def _cmd_study(args) -> int:
    from .paper.study import STUDY_FILES, run_study, study_table_md

    check_folder_writable(args.out, "--out", known=STUDY_FILES)
    res = run_study(args.per_type, particles=args.particles, seed=args.seed, out=args.out)
    print(study_table_md(res["rows"]))
    for r in res["retried"]:
        print(f"note: SIS lost every hypothesis on episode seed {r['seed']} ({r['perspective']}); {r['rerun']}")
    print(f"wrote {args.out}/study.csv, study_pairs.csv, study.png")
    return 0


def _cmd_foodtrucks(args) -> int:
    from .paper.foodtrucks import FILES, run_foodtrucks, table_md
    from .world.foodtrucks.data import load

    data = load(args.data)  # a missing or malformed data file fails before anything is written
    data.scenarios, data.human()
    check_folder_writable(args.out, "--out", known=FILES)
    res = run_foodtrucks(args.data, args.out, splits=args.splits, seed=args.seed)
    print(table_md(res))
    worst = max((a["max_abs_diff"] for a in res["agreement"]), default=float("nan"))
    print(f"largest difference from Baker's shipped predictions (every beta): {worst:.2g}")
    t = res["timing"]
    print(f"{t['scenarios']} scenarios x {t['betas']} betas x {len(t['models'])} models in {t['seconds']:.1f} s")
    print(f"wrote {args.out}/" + ", ".join(FILES))
    return 0


def _cmd_demo(args) -> int:
    """The main job: the paper's reproduction on shipped defaults, plus a picture of the world,
    written aside and swapped in whole (an interrupted demo leaves an earlier one as it was)."""
    from .output import output_folder
    from .paper.episodes import shipped_episode
    from .paper.reproduce import reproduce_into
    from .world import render

    check_folder_writable(args.out, "--out", known=DEMO_FILES)
    study = _study_table()
    with output_folder(args.out, "--out", known=DEMO_FILES) as stage:
        ep = shipped_episode("blind_pi_a")
        render.save_png(render.birds_eye(ep.config, ep.scenario, ep.poses[0]), stage / "world.png")
        render_episode(ep, stage / "blind_pi_a.gif")
        res = reproduce_into(stage, likelihood="pi_meta", particles=REPRODUCTION_PARTICLES, seed=args.seed,
                             study_table=study)
    _print_reproduction(res, args.out)
    return 0


def _cmd_train(args) -> int:
    import torch

    check_writable(args.out, "--out")  # before the training, not after it
    check_writable(Path(args.out).with_suffix(".curve.png"), "--out (its .curve.png)")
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


def _cmd_import_policy(args) -> int:
    check_writable(args.out, "--out")
    if not str(args.out).endswith(".pt"):
        raise InputError("--out", args.out, "write a .pt checkpoint (the suffix by which --policy and --likelihood "
                         "recognise one)")
    from .policies.sb3 import import_sb3_policy

    cmd = "publicself import-policy " + " ".join(sys.argv[2:]) if sys.argv[1:2] == ["import-policy"] else None
    res = import_sb3_policy(args.model, args.out, role=args.role, intention=args.intention, command=cmd)
    strips = f"{res['frame_stack']} stacked image strips" if res["frame_stack"] > 1 else "the image strip"
    what = ("pi_meta-style policy on belief features phi" if res["role"] == "meta" else
            f"actor policy for {res['intention']} on {strips}")
    print(f"wrote {args.out}: {what}, hidden layers {res['hidden']}, from {res['algorithm']} {args.model} "
          f"({res['steps']} steps, seed {res['seed']}); action probabilities agree with the model's to "
          f"{res['max_abs_diff']:.1e} on 512 observations")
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


def _ranges(steps) -> str:
    """``[1, 2, 3, 7]`` as ``'1-3, 7'``."""
    out, start, prev = [], None, None
    for t in [int(x) for x in steps] + [None]:
        if start is not None and (t is None or t != prev + 1):
            out.append(f"{start}" if start == prev else f"{start}-{prev}")
            start = None
        if t is not None and start is None:
            start = t
        prev = t
    return ", ".join(out)


def _cmd_infer(args) -> int:
    import numpy as np

    from . import inference, models
    from .world import Episode

    check_writable(args.out, "--out")
    ep = Episode.load(args.episode)
    spec = models.make(args.model, belief=args.belief, likelihood=args.likelihood, rationality=args.rationality)
    if args.engine == "enumerate":
        engine = inference.Enumeration(seed=args.seed)
    else:
        if args.particles is None or args.particles < 1:
            raise InputError("--particles", args.particles, "SIS needs a whole number of particles >= 1 (e.g. --particles 1000)")
        if args.max_particles is not None and args.max_particles < args.particles:
            raise InputError("--max-particles", args.max_particles, f"at least --particles ({args.particles}): the "
                             "effort grows from --particles up to --max-particles")
        engine = inference.SIS(particles=args.particles, islands=min(args.islands, args.particles), seed=args.seed,
                               populations=args.populations, target_error=args.target_error,
                               max_particles=args.max_particles)
    post = inference.infer(ep, spec, engine, progress=True)
    post.to_csv(args.out)
    se = post.mc_se
    extra = "" if args.engine == "enumerate" else f", Monte Carlo s.e. at most {np.nanmax(se):.3f}"
    print(f"wrote {args.out}: {len(post)} steps, final P(apple) = {post.p_apple[-1]:.3f}, "
          f"P(pear) = {post.p_pear[-1]:.3f} ({args.model}, {args.belief}, {args.engine}{extra})")
    if post.unresolved is not None and post.unresolved.any():
        bad = np.flatnonzero(post.unresolved)
        print(f"unresolved: {len(bad)} of {len(post)} steps (t = {_ranges(bad)}) have a standard error above "
              f"{args.target_error} at {int(post.particles.max()):,} particles; do not read them as decided (raise "
              "--max-particles, or use --engine enumerate where the state space is small)", file=sys.stderr)
    elif args.engine != "enumerate":
        bad = np.flatnonzero(~(se <= args.warn_se))
        if len(bad):
            print(f"warning: the Monte Carlo standard error exceeds {args.warn_se} at {len(bad)} of {len(post)} steps "
                  f"(largest {np.nanmax(se):.3f} at t = {int(np.nanargmax(se))}); rerun with more --particles "
                  "(or --engine enumerate where the state space is small) before trusting those steps", file=sys.stderr)
    return 0


def _cmd_fit(args) -> int:
    from . import models
    from .output import write_json
    from .world import Episode

    if args.out:
        check_writable(args.out, "--out")
    if args.grid is not None:
        lo, hi, n = args.grid
        if len(args.learn) != 1:
            raise InputError("--grid", args.grid, "a profile needs exactly one --learn setting")
        if not (n == int(n) and 2 <= n <= 1000 and lo < hi):
            raise InputError("--grid", args.grid, "LO < HI and a whole number N of values from 2 to 1,000")
    eps = [Episode.load(p) for p in args.episodes]
    spec = models.make(args.model, belief=args.belief, likelihood=args.likelihood, rationality=args.rationality)
    res = models.fit(spec, eps, args.learn, progress=True)
    import dataclasses

    out = {**{k: v for k, v in dataclasses.asdict(res).items() if k != "trace"},
           "model": {"perspective": args.model, "belief": args.belief, "likelihood": args.likelihood,
                     "rationality": args.rationality}, "episodes": [str(p) for p in args.episodes]}
    if args.grid is not None:
        import numpy as np

        lo, hi, n = args.grid
        values = np.linspace(lo, hi, int(n))
        out["profile"] = {"values": values.tolist(),
                          "log_likelihood": models.profile(spec, eps, args.learn[0], values).tolist()}
    if args.out:
        write_json(args.out, out)
    for k, v in res.estimate.items():
        print(f"{k} = {v:.4f} (s.e. {res.se[k]:.4f})")
    print(f"log likelihood {res.log_likelihood:.4f} over {res.n_actions} actions in {res.n_episodes} episodes; "
          f"{res.iterations} evaluations, {res.seconds:.1f} s" + (f"; wrote {args.out}" if args.out else ""))
    if not res.converged:
        print("warning: the optimiser stopped before the gradient vanished (a setting at its bound?)", file=sys.stderr)
    return 0


def _cmd_plot(args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .inference import read_posterior_csv
    from .world.render import check_figure_path, save_figure

    out = args.out or str(Path(args.posterior[0]).with_suffix(".png"))
    check_writable(check_figure_path(out, "--out"), "--out")
    frames = [read_posterior_csv(path) for path in args.posterior]  # every file checked before drawing
    fig, ax = plt.subplots(figsize=(6.5, 3.2))
    for path, df in zip(args.posterior, frames):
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
    save_figure(fig, out, dpi=120)
    print(f"wrote {out}")
    return 0


def _cmd_experiment_build(args) -> int:
    from .study import build_site

    m = build_site(args.out, args.episodes or (), shipped=not args.no_shipped)
    names = ", ".join(e["name"] for e in m["episodes"])
    print(f"wrote {args.out}: {len(m['episodes'])} episodes ({names}), {m['n_trials']} trials per participant, "
          f"a practice episode of {m['practice']['n_steps']} frames; open {Path(args.out) / 'index.html'} offline "
          f"or run `publicself experiment serve {args.out} --db study.sqlite`")
    return 0


def _cmd_experiment_serve(args) -> int:
    from .study.server import serve

    serve(args.site, args.db, args.port)
    return 0


def _cmd_experiment_export(args) -> int:
    from .study import export_csv

    n = export_csv(args.db, args.out, practice=args.practice)
    what = "practice trials" if args.practice else "judgments"
    print(f"wrote {args.out}: {n} {what} (participant, episode, step, p_apple, rt_ms, order, ...)")
    return 0


def _variants(texts):
    from .study.compare import VARIANTS, parse_variant

    return VARIANTS if not texts else [parse_variant(t) for t in texts]


def _cmd_compare(args) -> int:
    """``publicself compare``: judgments against every model variant (ppl_publicself.study.compare)."""
    from .study.compare import COMPARISON_FILES, Settings, compare, load_episodes

    check_folder_writable(args.out, "--out", known=COMPARISON_FILES)  # before the work
    eps = load_episodes(args.episodes or ())
    settings = Settings(rationality=args.rationality, p_detect=args.p_detect, q_away=args.q_away,
                        prior_apple=args.prior_apple)
    res = compare(args.judgments, args.out, episodes=eps, variants=_variants(args.models), settings=settings,
                  likelihood=args.likelihood, particles=args.particles, seed=args.seed, exclude=args.exclude,
                  exclude_threshold=args.exclude_threshold, bootstrap=args.bootstrap, splits=args.splits,
                  fit=args.fit or bool(args.grid), grid=args.grid, fit_score=args.fit_score)
    lab = res["data"]
    print(f"data: {lab['text']}")
    if res["excluded"]:
        print(f"excluded by the exclusion rule: {', '.join(res['excluded'])} (see exclusions.csv)")
    rel = res["reliability"]["all"]
    print(f"split-half reliability of the mean curve: {rel['reliability']:.3f}" if rel["splits"] else
          "split-half reliability: n/a (fewer than two participants)")
    print("ranking by pooled r over participant-steps (default settings):")
    for r in res["ranking"]:
        same = f"  (identical curve: {', '.join(r['identical_to'])})" if r["identical_to"] else ""
        rr = "n/a" if r["r"] is None else f"{r['r']:.3f}"
        ci = "" if r["ci_low"] is None else f" [{r['ci_low']:.3f}, {r['ci_high']:.3f}]"
        print(f"  {r['rank']}. {r['label']:28s} r = {rr}{ci}{same}")
    if res["ranking_fitted"] is not None:
        print("held-out (leave-one-episode-out) fit:")
        for r in res["ranking_fitted"]:
            folds = res["fit"]["variants"][f"{r['model']}/{r['belief']}"]["folds"]
            chosen = sorted({tuple(f["settings"].get(k) for k in res["fit"]["grid"]) for f in folds})
            rr = "n/a" if r["r"] is None else f"{r['r']:.3f}"
            print(f"  {r['rank']}. {r['label']:28s} held-out r = {rr}; chosen "
                  f"{', '.join(res['fit']['grid'])} per fold: {[c if len(c) > 1 else c[0] for c in chosen]}")
    for n in res["notes"]:
        print(f"note: {n}")
    print(f"wrote {args.out}/report.md, report.html, summary.json, ranking.csv and figures/ in {res['wall_time_s']:.0f} s")
    return 0


def _cmd_synthetic_judgments(args) -> int:
    """``publicself synthetic-judgments``: synthetic participants drawn from one model variant."""
    from .study.compare import load_episodes, parse_variant
    from .study.synthetic import synthetic_judgments, write_judgments

    check_writable(args.out, "--out")
    v = parse_variant(f"{args.model}/{args.belief}")
    if args.only_given and not args.episodes:
        raise InputError("--only-given", True, "give the episode files with --episodes FILE.json ...")
    eps = load_episodes(args.episodes or (), shipped=not args.only_given)
    table, _ = synthetic_judgments(v.model, v.belief, rationality=args.rationality, p_detect=args.p_detect,
                                   q_away=args.q_away, prior_apple=args.prior_apple, participants=args.participants,
                                   noise=args.noise, noise_space=args.noise_space, responder=args.responder,
                                   seed=args.seed, episodes=eps, likelihood=args.likelihood, particles=args.particles,
                                   progress=True)
    write_judgments(table, args.out)
    what = "random answers" if args.responder == "random" else \
        f"{v.label} at rationality {args.rationality:g} plus N(0, {args.noise:g}^2) noise in {args.noise_space} space"
    print(f"wrote {args.out}: {args.participants} SYNTHETIC participants (source = synthetic), {len(table)} answers "
          f"on {len(eps)} episodes: {what}, seed {args.seed}")
    return 0


def _interpret_episode(text: str):
    """An episode file, a shipped episode's name, or ``figure1`` (the paper's figure 1)."""
    from .paper.episodes import SHIPPED, shipped_episode
    from .paper.figure1 import walk_away
    from .world import Episode

    if Path(text).is_file():
        return Episode.load(text)
    if text in SHIPPED:
        return shipped_episode(text)
    if text == "figure1":
        return walk_away()
    raise InputError("episode", text, f"an episode file, figure1, or a shipped episode ({', '.join(SHIPPED)})")


def _cmd_interpret(args) -> int:
    import json

    from . import inference, models, pragmatics

    if args.out:
        check_writable(args.out, "--out")
    ep = _interpret_episode(args.episode)
    step = len(ep) - 1 if args.step is None else args.step
    iota0 = args.iota0
    if iota0 not in pragmatics.IOTA0_SOURCES:
        try:
            iota0 = float(iota0)
        except ValueError:
            raise InputError("--iota0", args.iota0, "target (the episode's target), privateself, or P(apple) as a "
                             "number in [0, 1]") from None
    spec = models.make("publicself", belief=args.belief, likelihood=args.likelihood, rationality=args.rationality)
    engine = (inference.Enumeration(seed=args.seed) if args.belief == "deterministic"
              else inference.SIS(particles=args.particles, seed=args.seed))
    names = {"step": "--step", "utterance": "--utterance", "referents": "--referents", "iota0": "--iota0"}
    try:
        res = pragmatics.interpret(ep, step, args.utterance, args.referents, model=spec, engine=engine, iota0=iota0,
                                   noise=args.noise, threshold=args.threshold)
    except InputError as e:
        head = (e.field or "").split("[")[0]
        if head in names:
            raise InputError(names[head] + (e.field or "")[len(head):], e.value, e.hint) from None
        raise
    if args.out:
        from .output import write_json

        write_json(args.out, res.to_dict())
    if args.json:
        print(json.dumps(res.to_dict()))
    else:
        print(res.report())
        if args.out:
            print(f"wrote {args.out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="publicself", description="Bayesian theory of mind for RL agents: the PublicSelf model.")
    from ._version import __version__

    p.add_argument("--version", action="version", version=f"ppl-publicself {__version__}")
    p.add_argument("--plugin", action="append", default=[], metavar="FILE.py",
                   help="a Python file to run first, which may register perspectives, likelihoods and actor policies "
                        "(models.register_perspective, policies.register_likelihood, policies.register_actor_policy); "
                        "installed packages do so through entry points without it")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("scenario", help="write a random scenario file")
    s.add_argument("--seed", type=SEED, required=True)
    s.add_argument("--out", required=True)
    s.set_defaults(func=_cmd_scenario)

    s = sub.add_parser("simulate", help="roll out a policy, or replay recorded actions, and write an episode")
    s.add_argument("--scenario", help="scenario JSON file (default: a random one from --seed)")
    s.add_argument("--seed", type=SEED, help="seed of the random scenario and of the policy")
    s.add_argument("--policy", default="random",
                   help="pi_a, pi_p, pi_meta, heuristic, random (default), a .pt checkpoint, or a stable-baselines3 "
                        ".zip model trained on this package's environment (trusted files only: loading a .zip "
                        "unpickles code)")
    s.add_argument("--target", choices=["apple", "pear"], help="the actor's target kind (default: the policy's, else apple)")
    s.add_argument("--actions", help="episode file whose actions to replay in --scenario (a counterfactual)")
    s.add_argument("--max-steps", type=whole_number(1, MAX_STEPS, "a step limit"),
                   help="step limit (default: the world's, 200)")
    s.add_argument("--out", required=True, help="episode JSON to write")
    s.set_defaults(func=_cmd_simulate)

    s = sub.add_parser("render", help="render an episode as a GIF (or one frame as a PNG)")
    s.add_argument("episode")
    s.add_argument("--out", required=True)
    s.add_argument("--fps", type=finite_number(*FPS_RANGE, f"frames per second from {FPS_RANGE[0]} to {FPS_RANGE[1]:g}"),
                   default=6.0)
    s.add_argument("--step", type=whole_number(0, MAX_STEPS, "a step number"),
                   help="for a .png: the step to draw (default: the last)")
    s.set_defaults(func=_cmd_render)

    s = sub.add_parser("train", help="train pi_meta (meta) or an actor policy (actor) with PPO")
    s.add_argument("role", choices=["meta", "actor"])
    s.add_argument("--intention", choices=["apple", "pear"], default="apple", help="the actor's target (actor only)")
    s.add_argument("--steps", type=whole_number(1, MAX_TRAIN_STEPS, "a number of environment steps"), default=1_000_000)
    s.add_argument("--seed", type=SEED, default=0)
    s.add_argument("--envs", type=whole_number(1, MAX_ENVS, "a number of parallel environments"), default=8,
                   help="parallel environments (default 8)")
    s.add_argument("--threads", type=whole_number(1, MAX_THREADS, "a number of torch threads"), default=1,
                   help="torch threads (default 1)")
    s.add_argument("--out", required=True, help="checkpoint .pt to write (a .curve.png goes next to it)")
    s.set_defaults(func=_cmd_train)

    s = sub.add_parser("evaluate", help="success, wrong-fruit and timeout rates of a policy on random scenarios")
    s.add_argument("policy", help="pi_meta, pi_a, pi_p, heuristic, random, a .pt checkpoint, or a "
                                  "stable-baselines3 .zip model (trusted files only)")
    s.add_argument("--intention", choices=["apple", "pear"], help="target (default: the policy's own, apple for pi_meta)")
    s.add_argument("--episodes", type=whole_number(1, MAX_EPISODES, "a number of episodes"), default=500)
    s.add_argument("--seed", type=SEED, default=0)
    s.add_argument("--json", action="store_true", help="print only one JSON object")
    s.set_defaults(func=_cmd_evaluate)

    s = sub.add_parser("import-policy", help="convert a stable-baselines3 PPO/A2C MlpPolicy .zip to a .pt checkpoint",
                       description="Convert a stable-baselines3 model trained on this package's environment "
                                   "(PPO or A2C, MlpPolicy with tanh layers: their default) to the package's "
                                   "plain-torch checkpoint. A .zip is trusted code: loading it unpickles objects.")
    s.add_argument("model", help="the stable-baselines3 .zip (written by model.save)")
    s.add_argument("--out", required=True, help="checkpoint .pt to write")
    s.add_argument("--role", choices=["actor", "meta"],
                   help="actor (image strips) or meta (belief features phi); default: what the model's "
                        "observation space says (checked)")
    s.add_argument("--intention", choices=["apple", "pear"],
                   help="actor only: the target it was trained for (default apple; a .zip does not record it)")
    s.set_defaults(func=_cmd_import_policy)

    s = sub.add_parser("infer", help="posterior over the intention, step by step, for an episode")
    s.add_argument("episode")
    s.add_argument("--model", default="publicself", type=perspective_name,
                   help="privateself, btom, publicself (default), or a registered perspective (see --plugin)")
    s.add_argument("--belief", choices=["deterministic", "probabilistic"], default="deterministic")
    s.add_argument("--engine", choices=["enumerate", "sis"], default=None,
                   help="default: enumerate for deterministic beliefs, sis for probabilistic")
    s.add_argument("--particles", type=PARTICLES, default=None, help="SIS particles (default 1000)")
    s.add_argument("--target-error", type=finite_number(0.0, 0.5, "a standard error above 0 and at most 0.5", above=True),
                   default=0.02, help="SIS: the standard error every step should reach; the particles double (from "
                   "--particles, up to --max-particles) until it does, and steps that do not are reported unresolved "
                   "(default 0.02)")
    s.add_argument("--max-particles", type=PARTICLES, default=None, help="SIS: the most particles the effort may "
                   "grow to (default 16000)")
    s.add_argument("--populations", choices=["hypothesis", "shared"], default="hypothesis",
                   help="SIS: independent populations per intention hypothesis, with the jackknife standard error "
                        "(default), or one shared population with the genealogy's (the earlier scheme)")
    s.add_argument("--islands", type=whole_number(1, MAX_PARTICLES, "a number of islands"), default=1,
                   help="SIS with --populations shared: independent filters the particles are split into (default 1: "
                        "one population, whose standard error comes from its genealogy; k > 1: from the spread of k "
                        "filters)")
    s.add_argument("--warn-se", type=finite_number(0.0, 1.0, "a standard error above 0 and at most 1", above=True),
                   default=0.02,
                   help="SIS with --populations shared: warn when the Monte Carlo standard error of P(apple) exceeds this "
                        "at some step (default 0.02)")
    s.add_argument("--likelihood", default="pi_meta", help="pi_meta (default), heuristic, or a pi_meta checkpoint")
    s.add_argument("--rationality", type=finite_number(0.0, MAX_RATIONALITY, f"a number from 0 to {MAX_RATIONALITY:g}"),
                   default=1.0)
    s.add_argument("--seed", type=SEED, default=0)
    s.add_argument("--out", required=True, help="posterior CSV to write")
    s.set_defaults(func=_cmd_infer)

    s = sub.add_parser("fit", help="fit a model's settings (rationality, p_detect, ...) to episodes by exact "
                                   "maximum likelihood (small worlds)")
    s.add_argument("episodes", nargs="+")
    s.add_argument("--model", default="btom", type=perspective_name,
                   help="privateself, btom (default), publicself, or a registered perspective (see --plugin)")
    s.add_argument("--belief", choices=["deterministic", "probabilistic"], default="probabilistic")
    s.add_argument("--likelihood", default="heuristic", help="heuristic (default), pi_meta, or a pi_meta checkpoint")
    s.add_argument("--rationality", type=finite_number(0.0, MAX_RATIONALITY, f"a number from 0 to {MAX_RATIONALITY:g}"),
                   default=1.0, help="the starting value, or the fixed value when it is not learned")
    s.add_argument("--learn", nargs="+", choices=["rationality", "p_detect", "q_away", "p_apple"],
                   default=["rationality"])
    s.add_argument("--grid", nargs=3, type=finite_number(-1e6, 1e6, "a number"), metavar=("LO", "HI", "N"),
                   help="also profile the one learned setting on N values from LO to HI (the grid search)")
    s.add_argument("--out", help="JSON with the estimates, standard errors and (with --grid) the profile")
    s.set_defaults(func=_cmd_fit)

    s = sub.add_parser("plot", help="plot posterior CSVs (probability curves) to a PNG")
    s.add_argument("posterior", nargs="+")
    s.add_argument("--out", help="figure to write; its suffix picks the format, e.g. .png or .pdf "
                                 "(default: a .png next to the first CSV)")
    s.set_defaults(func=_cmd_plot)

    s = sub.add_parser("episodes", help="check that the shipped episodes reproduce from their seeds, or --search anew")
    s.add_argument("--search", action="store_true", help="run the seed search and write the six episodes")
    s.add_argument("--out", help="with --search: folder to write to (default: the package's episodes/)")
    s.set_defaults(func=_cmd_episodes)

    s = sub.add_parser("reproduce", help="the paper's six episodes under every model: figures and a claims report")
    s.add_argument("--out", default="reproduction")
    s.add_argument("--likelihood", default="pi_meta")
    s.add_argument("--particles", type=PARTICLES, default=REPRODUCTION_PARTICLES)
    s.add_argument("--seed", type=SEED, default=0)
    s.set_defaults(func=_cmd_reproduce)

    s = sub.add_parser("study", help="simulated-observer study: PublicSelf against BToM on random episodes")
    s.add_argument("--per-type", type=whole_number(1, MAX_PER_TYPE, "a number of episodes per type"), default=200)
    s.add_argument("--particles", type=PARTICLES, default=2000)
    s.add_argument("--seed", type=SEED, default=0)
    s.add_argument("--out", default="study")
    s.set_defaults(func=_cmd_study)

    s = sub.add_parser("foodtrucks", help="Baker et al. (2017) food trucks: BToM, PublicSelf and alternatives "
                       "against people (data read from --data, never shipped)")
    s.add_argument("--data", required=True, help="a clone of clbaker/BToM, or a folder holding its .mat files")
    s.add_argument("--out", default="foodtrucks")
    s.add_argument("--splits", type=whole_number(1, 100_000, "a number of cross-validation splits"), default=200)
    s.add_argument("--seed", type=SEED, default=0, help="seed of the cross-validation splits")
    s.set_defaults(func=_cmd_foodtrucks)

    s = sub.add_parser("compare", help="people's judgments (a CSV) against every model variant: r per type and "
                                       "episode, curves, reliability, ranking, report",
                       description="Line judgments (CSV columns participant, episode, step, p_apple) up with the "
                                   "posteriors of PublicSelf, BToM and PrivateSelf in both belief modes; write "
                                   "summary.json, a ranking, figures and a report to --out. See "
                                   "ppl_publicself/study/compare.py for the definitions.")
    s.add_argument("judgments", help="judgments CSV: participant, episode, step (posterior row t), p_apple in [0, 1]")
    s.add_argument("--out", default="comparison", help="folder to write (replaced whole; default comparison)")
    s.add_argument("--episodes", nargs="+", metavar="FILE.json",
                   help="episode files the judgments refer to, besides the six shipped ones")
    s.add_argument("--models", nargs="+", metavar="MODEL/BELIEF",
                   help="variants to compare (default all six: publicself, btom, privateself x deterministic, "
                        "probabilistic)")
    s.add_argument("--no-exclude", dest="exclude", action="store_false",
                   help="turn the exclusion rule off (default on: drop participants whose mean |p - 0.5| before the "
                        "observer sees any action exceeds --exclude-threshold)")
    s.add_argument("--exclude-threshold", type=finite_number(0.0, 0.5, "a number from 0 to 0.5"), default=0.2,
                   help="the exclusion rule's threshold (default 0.2)")
    s.add_argument("--fit", action="store_true",
                   help="also fit settings on a grid by leave-one-episode-out cross-validation (held-out figures only)")
    s.add_argument("--grid", nargs="+", metavar="NAME=V1,V2,...",
                   help="the fit's grid (implies --fit; default rationality=0.25,0.5,1,2,4); names: rationality, "
                        "p_detect, q_away, prior_apple")
    s.add_argument("--fit-score", choices=["mse", "r"], default="mse",
                   help="what the fit maximises on the training episodes: -mean squared error (default) or pooled r")
    s.add_argument("--likelihood", default="pi_meta", help="pi_meta (default), heuristic, or a pi_meta checkpoint")
    s.add_argument("--rationality", type=finite_number(0.0, MAX_RATIONALITY, f"a number from 0 to {MAX_RATIONALITY:g}"),
                   default=1.0, help="the models' rationality (default 1; the fit's starting point for other settings)")
    s.add_argument("--p-detect", type=finite_number(0.0, 1.0, "a probability"), default=0.8)
    s.add_argument("--q-away", type=finite_number(0.0, 1.0, "a probability"), default=0.5)
    s.add_argument("--prior-apple", type=finite_number(0.0, 1.0, "a probability from 0 to 1"), default=0.5)
    s.add_argument("--particles", type=PARTICLES, default=2000, help="SIS particles of probabilistic beliefs (default 2000)")
    s.add_argument("--bootstrap", type=whole_number(10, 1_000_000, "a number of resamples"), default=1000,
                   help="bootstrap resamples of the participants (default 1000)")
    s.add_argument("--splits", type=whole_number(1, 1_000_000, "a number of splits"), default=200,
                   help="random halves for the split-half reliability (default 200)")
    s.add_argument("--seed", type=SEED, default=0, help="seed of SIS, the bootstrap and the splits")
    s.set_defaults(func=_cmd_compare)

    s = sub.add_parser("synthetic-judgments", help="SYNTHETIC participants drawn from one model variant, as a "
                                                   "judgments CSV labelled source=synthetic")
    s.add_argument("--model", default="publicself", type=perspective_name, help="publicself (default), btom, privateself")
    s.add_argument("--belief", choices=["deterministic", "probabilistic"], default="deterministic")
    s.add_argument("--rationality", type=finite_number(0.0, MAX_RATIONALITY, f"a number from 0 to {MAX_RATIONALITY:g}"),
                   default=1.0)
    s.add_argument("--p-detect", type=finite_number(0.0, 1.0, "a probability"), default=0.8)
    s.add_argument("--q-away", type=finite_number(0.0, 1.0, "a probability"), default=0.5)
    s.add_argument("--prior-apple", type=finite_number(0.0, 1.0, "a probability from 0 to 1"), default=0.5)
    s.add_argument("--participants", type=whole_number(1, 100_000, "a number of participants"), default=20)
    s.add_argument("--noise", type=finite_number(0.0, 10.0, "a standard deviation from 0 to 10"), default=0.1,
                   help="SD of the Gaussian noise added to the model's P(apple) (default 0.1)")
    s.add_argument("--noise-space", choices=["probability", "logit"], default="probability",
                   help="add the noise to the probability (then clip to [0, 1]; default) or to its logit")
    s.add_argument("--responder", choices=["model", "random"], default="model",
                   help="model (default): noisy model answers; random: uniform answers, ignoring the model")
    s.add_argument("--episodes", nargs="+", metavar="FILE.json", help="episode files to add to the six shipped ones")
    s.add_argument("--only-given", action="store_true", help="use only the --episodes files, not the shipped ones")
    s.add_argument("--likelihood", default="pi_meta")
    s.add_argument("--particles", type=PARTICLES, default=2000, help="SIS particles for probabilistic beliefs")
    s.add_argument("--seed", type=SEED, default=0, help="seed of the noise, the episode orders and SIS")
    s.add_argument("--out", required=True, help="judgments CSV to write")
    s.set_defaults(func=_cmd_synthetic_judgments)

    s = sub.add_parser("interpret", help="interpret what the observer says through the intention it attributes "
                                         "(iota2), under trust and distrust, and whether to act on it",
                       description="Interpret an utterance said at step --step of an episode (paper sections 2.1 and "
                                   "2.2): its meaning under trust (formula 5) and distrust (formula 6) from PublicSelf's "
                                   "iota2, and whether to act on it, comparing iota2 with the actor's own intention "
                                   "iota0. See ppl_publicself/pragmatics for the literal meanings and the speaker.")
    s.add_argument("episode", help="an episode file, figure1 (the paper's figure 1), or a shipped episode's name")
    s.add_argument("--step", type=whole_number(0, MAX_STEPS, "a step"), default=None,
                   help="the step at which it is said (a posterior row: after action --step; default the last)")
    s.add_argument("--utterance", required=True,
                   help='"you can get this" (this), "no, the other one" (other) or "not that one" (not-that)')
    s.add_argument("--referents", nargs="+", required=True, metavar="REF",
                   help="apple or pear (objects the observer holds) or fruit indices it sees; for other and "
                        "not-that, that one (the object the actor heads for) first")
    s.add_argument("--iota0", default="target",
                   help="the actor's own intention: target (the episode's target; default), privateself, or P(apple)")
    s.add_argument("--belief", choices=["deterministic", "probabilistic"], default="deterministic")
    s.add_argument("--likelihood", default="pi_meta", help="pi_meta (default), heuristic, or a pi_meta checkpoint")
    s.add_argument("--rationality", type=finite_number(0.0, MAX_RATIONALITY, f"a number from 0 to {MAX_RATIONALITY:g}"),
                   default=1.0)
    s.add_argument("--particles", type=PARTICLES, default=1000, help="SIS particles for probabilistic beliefs")
    s.add_argument("--seed", type=SEED, default=0)
    s.add_argument("--noise", type=finite_number(0.0, 1.0, "a probability"), default=0.05,
                   help="the speaker's chance of saying any alternative at random (default 0.05)")
    s.add_argument("--threshold", type=finite_number(0.0, 1.0, "a probability"), default=0.5,
                   help="act on the utterance when P(agree) exceeds this (default 0.5)")
    s.add_argument("--json", action="store_true", help="print one JSON object instead of the text report")
    s.add_argument("--out", help="also write the JSON record to this file")
    s.set_defaults(func=_cmd_interpret)

    s = sub.add_parser("demo", help="the main job on shipped defaults (the paper's reproduction)")
    s.add_argument("--out", default="demo_out")
    s.add_argument("--seed", type=SEED, default=0, help="seed of the SIS runs")
    s.set_defaults(func=_cmd_demo)

    e = sub.add_parser("experiment", help="the paper's human study: build the browser experiment, serve it, export "
                                          "the judgments",
                       description="The paper's human study (section 5): participants watch episodes from the "
                                   "observer's view and answer at every frame how likely the robot wants an apple.")
    esub = e.add_subparsers(dest="experiment_command", required=True, metavar="{build,serve,export}")
    s = esub.add_parser("build", help="write the experiment site: frames, manifest, the jsPsych page")
    s.add_argument("--out", required=True, help="folder to write (replaced whole if it holds an earlier site)")
    s.add_argument("--episodes", nargs="+", metavar="FILE.json", help="episode files to show besides the six shipped ones")
    s.add_argument("--no-shipped", action="store_true", help="show only the --episodes, not the six shipped episodes")
    s.set_defaults(func=_cmd_experiment_build)
    s = esub.add_parser("serve", help="serve a site on 127.0.0.1 and store every trial in SQLite")
    s.add_argument("site", help="a folder written by `publicself experiment build`")
    s.add_argument("--db", required=True, help="SQLite file to store the trials in (created if missing)")
    s.add_argument("--port", type=whole_number(0, 65535, "a port number (0: any free port)"), default=8000,
                   help="port on 127.0.0.1 (default 8000; 0 picks a free one and prints it)")
    s.set_defaults(func=_cmd_experiment_serve)
    s = esub.add_parser("export", help="write the stored judgments as a tidy CSV")
    s.add_argument("--db", required=True, help="the SQLite file `serve` wrote")
    s.add_argument("--out", required=True, help="CSV to write")
    s.add_argument("--practice", action="store_true", help="write the practice trials instead (never mixed with the data)")
    s.set_defaults(func=_cmd_experiment_export)
    return p


def _os_error_message(e: OSError) -> str:
    """One line for an OS failure: the path(s) and the system's words."""
    paths = [str(f) for f in (e.filename, e.filename2) if f is not None]
    words = e.strerror or str(e)
    return f"{' -> '.join(paths)}: {words}" if paths else words


def _say(message: str) -> None:
    """Print ``message`` as the last line on stderr: progress bars still open (a command stopped
    midway) are closed first, so they neither run into the message nor redraw after it."""
    tqdm = getattr(sys.modules.get("tqdm"), "tqdm", None)
    for bar in list(getattr(tqdm, "_instances", ())):
        try:
            bar.close()
        except Exception:  # a bar in a broken state must not hide the message
            pass
    print(message, file=sys.stderr)


def perspective_name(text: str) -> str:
    """An argparse ``type=``: a built-in, registered (``--plugin``) or installed perspective."""
    from .models.evidence import perspective_names

    names = perspective_names()
    if text not in names:
        raise argparse.ArgumentTypeError(f"= {text!r}: unknown perspective; use one of {', '.join(names)} "
                                         "(or register one in a file given with --plugin)")
    return text


def _plugins_first(argv) -> None:
    """Run the ``--plugin`` files before the command line is parsed, so that what they register
    is known to its checks (a malformed ``--plugin`` is left to the full parser to report)."""
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--plugin", action="append", default=[])
    try:
        known, _ = pre.parse_known_args(argv)
    except SystemExit:
        return
    for path in known.plugin:
        _load_plugin(path)


def _load_plugin(path: str) -> None:
    """Run a user's plugin file (it registers what it defines); its errors are the user's input."""
    import runpy

    p = Path(path)
    if p.suffix != ".py" or not p.is_file():
        raise InputError("--plugin", path, "a Python file (.py) that registers perspectives, likelihoods or policies")
    try:
        runpy.run_path(str(p), run_name=f"publicself_plugin_{p.stem}")
    except InputError as e:
        raise InputError("--plugin", path, f"it raised: {e}") from None
    except Exception as e:  # a user's file: any failure is reported in one line
        raise InputError("--plugin", path, f"running it failed: {type(e).__name__}: {e}") from None


def main(argv: list[str] | None = None) -> int:
    """Run the ``publicself`` command line; returns the exit code.

    The one place where the outside world meets a command: a refused argument or input ends in one
    line and exit code 2, a failure of the system (a full disk, a file that vanished: ``OSError``)
    in one line naming the path and exit code 1, Ctrl-C in one line and exit code 130; never in a
    traceback."""
    command = "publicself"
    try:
        _plugins_first(sys.argv[1:] if argv is None else argv)
        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except ArgumentRefused as e:
            print(f"{e.prog}: error: {_argument_message(e.message)} (see `{e.prog} --help`)", file=sys.stderr)
            return 2
        command = f"publicself {args.command}" + (f" {args.experiment_command}" if args.command == "experiment" else "")
        if args.command == "infer":
            if args.engine is None:
                args.engine = "enumerate" if args.belief == "deterministic" else "sis"
            if args.engine == "sis" and args.particles is None:
                args.particles = 1000
        return args.func(args)
    except InputError as e:
        _say(f"{command}: error: {e}")
        return 2
    except KeyboardInterrupt:
        _say(f"{command}: interrupted (no output file was left half-written)")
        return 130
    except MemoryError:
        _say(f"{command}: error: out of memory; use smaller settings (e.g. fewer --particles)")
        return 1
    except OSError as e:
        _say(f"{command}: error: {_os_error_message(e)}")
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
