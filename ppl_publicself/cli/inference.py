"""The inference commands: ``infer``, ``fit`` and ``plot``."""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import InputError
from ..output import check_writable, write_json
from ._args import (MAX_PARTICLES, MAX_RATIONALITY, PARTICLES, SEED, SEED_MAX, add_cluster_flags, add_model_flags, finite_number,
                    whole_number)


# ---------------------------------------------------------------------- infer
def _engine_name(text: str) -> str:
    """An engine's name as the CLI spells it: the Python class names are taken too."""
    low = text.strip().lower()
    return {"enumeration": "enumerate", "exact": "enumerate"}.get(low, low)


def add_infer(sub) -> None:
    s = sub.add_parser("infer", help="posterior over the intention, step by step, for an episode")
    s.add_argument("episode", help="the episode JSON to infer the actor's intention from")
    add_model_flags(s, model="publicself", belief="deterministic", likelihood="pi_meta")
    s.add_argument("--engine", type=_engine_name, choices=["enumerate", "sis"], default=None,
                   help="enumerate (inference.Enumeration, exact; 'enumeration' is the same) or sis (inference.SIS); "
                        "default: enumerate for deterministic beliefs, sis for probabilistic")
    s.add_argument("--particles", type=PARTICLES, default=None, help="SIS particles to start from (default 2000)")
    s.add_argument("--target-error", type=finite_number(0.0, 0.5, "a standard error above 0 and at most 0.5", above=True),
                   default=0.02, help="SIS: the standard error every step should reach; the particles double (from "
                   "--particles, up to --max-particles) until it does, and steps that do not are reported unresolved "
                   "(default 0.02)")
    s.add_argument("--max-particles", type=PARTICLES, default=None, help="SIS: the most particles the effort may "
                   "grow to (default 16000)")
    s.add_argument("--exact-states", type=whole_number(0, 10**8, "a number of states"), default=20000,
                   help="SIS: the populations stay one exact population while it holds at most this many states, and "
                        "split into per-intention replicates only when it outgrows them (default 20000; 0: --particles)")
    s.add_argument("--exact-growth", type=whole_number(0, 10**4, "a number of states per particle"), default=None,
                   help="SIS: when the effort grows, the exact population may hold up to this many states per particle "
                        "(at least --exact-states) before it splits (default: the engine's; 0: --exact-states)")
    s.add_argument("--flag-after", type=whole_number(0, 10**4, "a number of steps"), default=None,
                   help="SIS: the steps after an unresolved step that are reported unresolved too (default: the "
                        "engine's, 2; 0: only the steps whose standard error stays above --target-error)")
    s.add_argument("--candidate-factor", type=whole_number(1, 1024, "a number of successors per particle"), default=None,
                   help="SIS: the successors per particle that the action weighs within a step before they are "
                        "resampled (default 2 with per-intention populations, 16 with a shared one); more costs time "
                        "in proportion and lowers the error where several fruits may be noticed at once")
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
    s.add_argument("--seed", type=SEED, default=0, help="seed of the inference engine (SIS draws its particles from it)")
    s.add_argument("--chains", type=whole_number(1, 64, "a number of independent runs"), default=1,
                   help="SIS: run this many independent seeds (--seed, --seed + 1, ...) and write their pooled "
                        "posterior (inference.pool): its error covers their spread, and the steps where two runs "
                        "disagree beyond their errors are unresolved (default 1)")
    s.add_argument("--out", required=True, help="posterior CSV to write (and beside it OUT.json: the versions, the "
                   "arguments, the episode file's SHA-256 and the settings that made it)")
    add_cluster_flags(s)  # --chains: the runs spread over the workers
    s.set_defaults(func=_cmd_infer)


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


def _engine(args):
    """The engine ``infer``'s flags ask for: enumeration for deterministic beliefs and SIS (from 2,000
    particles) for probabilistic ones unless ``--engine`` and ``--particles`` say otherwise."""
    from .. import inference

    if args.engine is None:
        args.engine = "enumerate" if args.belief == "deterministic" else "sis"
    if args.engine == "sis" and args.particles is None:
        args.particles = inference.SIS.particles
    if args.engine == "enumerate":
        return inference.Enumeration(seed=args.seed)
    if args.particles is None or args.particles < 1:
        raise InputError("--particles", args.particles, "SIS needs a whole number of particles >= 1 (e.g. --particles 1000)")
    if args.max_particles is not None and args.max_particles < args.particles:
        raise InputError("--max-particles", args.max_particles, f"at least --particles ({args.particles}): the "
                         "effort grows from --particles up to --max-particles")
    given = {k: getattr(args, k) for k in ("exact_growth", "flag_after") if getattr(args, k) is not None}  # else the engine's
    return inference.SIS(particles=args.particles, islands=min(args.islands, args.particles), seed=args.seed,
                         populations=args.populations, target_error=args.target_error, max_particles=args.max_particles,
                         exact_states=args.exact_states, candidate_factor=args.candidate_factor, **given)


def _provenance_path(out) -> str:
    """Where ``infer`` records how its CSV was made: ``post.csv`` -> ``post.csv.json``."""
    return f"{out}.json"


def _provenance(post, args) -> dict:
    """What made a posterior CSV, for a reader who has only the file: the package and library
    versions, the command's arguments, the episode file's SHA-256, and the model's and engine's
    settings as the ArviZ export records them (``idata_attrs``). No time stamp: the same run
    writes the same bytes."""
    import hashlib
    import platform

    import numpy as np
    import pyro
    import torch

    from .._version import __version__
    from ..inference.arviz import idata_attrs

    # the arguments that shape the result (where the runs ran does not: --workers, --scheduler)
    given = {k: v for k, v in sorted(vars(args).items())
             if k not in ("func", "workers", "scheduler") and isinstance(v, (str, int, float, bool))}
    return {"format": "ppl-publicself-posterior-provenance", "version": 1, "csv": Path(args.out).name,
            "command": "infer", "arguments": given,
            "episode_file": {"name": Path(args.episode).name,
                             "sha256": hashlib.sha256(Path(args.episode).read_bytes()).hexdigest()},
            "model_and_engine": idata_attrs(post),
            "versions": {"ppl_publicself": __version__, "python": platform.python_version(),
                         "torch": torch.__version__, "pyro": pyro.__version__, "numpy": np.__version__}}


def _cmd_infer(args) -> int:
    import numpy as np

    from .. import inference, models
    from ..world import Episode

    check_writable(args.out, "--out")
    check_writable(_provenance_path(args.out), "--out (its provenance file)")
    ep = Episode.load(args.episode)
    spec = models.make(args.model, belief=args.belief, likelihood=args.likelihood, rationality=args.rationality)
    eng = _engine(args)
    if args.chains > 1 and args.engine == "enumerate":
        raise InputError("--chains", args.chains, "1 with --engine enumerate (exact enumeration gives the same answer "
                         "every run), or --engine sis for independent sampled runs")
    if args.chains > 1 and args.seed + args.chains - 1 > SEED_MAX:
        raise InputError("--chains", args.chains, f"at most {SEED_MAX - args.seed + 1} from --seed {args.seed} "
                         f"(the runs take seeds --seed .. --seed + chains - 1, at most {SEED_MAX})")
    if args.chains == 1 and (args.workers or args.scheduler):
        raise InputError("--workers" if args.workers else "--scheduler", args.workers or args.scheduler,
                         "only with --chains 2 or more (the independent runs are what it spreads; one run is one task)")
    posts = inference.infer_chains(ep, spec, eng, chains=args.chains, progress=True, workers=args.workers,
                                   scheduler=args.scheduler) if args.chains > 1 else \
        [inference.infer(ep, spec, eng, progress=True)]
    post = inference.pool(posts) if len(posts) > 1 else posts[0]
    write_json(_provenance_path(args.out), _provenance(post, args))  # first: a CSV never lacks its record
    post.to_csv(args.out)
    se = post.mc_se
    extra = "" if args.engine == "enumerate" else f", Monte Carlo s.e. at most {np.nanmax(se):.3f}"
    runs = f", pooled over {args.chains} runs" if args.chains > 1 else ""
    print(f"wrote {args.out}: {len(post)} steps, final P(apple) = {post.p_apple[-1]:.3f}, "
          f"P(pear) = {post.p_pear[-1]:.3f} ({args.model}, {args.belief}, {args.engine}{extra}{runs}); "
          f"how it was made: {_provenance_path(args.out)}")
    if post.unresolved is not None and post.unresolved.any():
        bad = np.flatnonzero(post.unresolved)
        after = getattr(eng, "flag_after", 0)
        top = max(int(p.particles.max()) for p in posts)
        apart = post.meta.get("pooled", {}).get("disagree_steps", [])
        print(f"unresolved: {len(bad)} of {len(post)} steps (t = {_ranges(bad)}) have a standard error above "
              f"{args.target_error} at {top:,} particles"
              + (f", or follow such a step by at most {after}" if after else "")
              + (f", or the {args.chains} runs disagree there beyond their errors (t = {_ranges(apart)})" if apart else "")
              + "; do not read them as decided (raise --max-particles, or use --engine enumerate where the state "
              "space is small)", file=sys.stderr)
    elif args.engine != "enumerate":
        bad = np.flatnonzero(~(se <= args.warn_se))
        if len(bad):
            print(f"warning: the Monte Carlo standard error exceeds {args.warn_se} at {len(bad)} of {len(post)} steps "
                  f"(largest {np.nanmax(se):.3f} at t = {int(np.nanargmax(se))}); rerun with more --particles "
                  "(or --engine enumerate where the state space is small) before trusting those steps", file=sys.stderr)
    return 0


# ---------------------------------------------------------------------- fit
def add_fit(sub) -> None:
    s = sub.add_parser("fit", help="fit a model's settings (rationality, p_detect, ...) to episodes by exact "
                                   "maximum likelihood (small worlds)")
    s.add_argument("episodes", nargs="+", help="the episode JSON files whose actions the settings are fitted to")
    add_model_flags(s, model="btom", belief="probabilistic", likelihood="heuristic",
                    rationality="the starting value, or the fixed value when it is not learned")
    s.add_argument("--learn", nargs="+", choices=["rationality", "p_detect", "q_away", "p_apple"],
                   default=["rationality"], help="the settings to learn (default rationality); the others stay fixed")
    s.add_argument("--grid", nargs=3, type=finite_number(-1e6, 1e6, "a number"), metavar=("LO", "HI", "N"),
                   help="also profile the one learned setting on N values from LO to HI (the grid search)")
    s.add_argument("--max-iter", type=whole_number(1, 1000, "a number of L-BFGS iterations"), default=100,
                   help="L-BFGS iterations at most (default 100; evaluations at most 5/4 of that): the budget "
                        "stated before the fit starts")
    s.add_argument("--out", help="JSON with the estimates, standard errors and (with --grid) the profile")
    add_cluster_flags(s)  # the profile's values are spread over the workers
    s.set_defaults(func=_cmd_fit)


#: the values each setting ``fit --grid`` may profile: (low, high, low open?, in words)
_GRID_RANGE = {"rationality": (0.0, MAX_RATIONALITY, True, f"above 0 and at most {MAX_RATIONALITY:g}"),
               "p_detect": (0.0, 1.0, False, "probabilities from 0 to 1"),
               "q_away": (0.0, 1.0, False, "probabilities from 0 to 1"),
               "p_apple": (0.0, 1.0, False, "probabilities from 0 to 1")}


def _check_fit_args(args) -> None:
    """``fit``'s checks of ``--out`` and ``--grid``, before any work."""
    if args.out is not None:
        if not args.out.strip():
            raise InputError("--out", args.out, "a file name for the JSON of the estimates, e.g. --out fit.json")
        check_writable(args.out, "--out")
    if args.grid is not None:
        lo, hi, n = args.grid
        if len(args.learn) != 1:
            raise InputError("--grid", args.grid, "a profile needs exactly one --learn setting")
        if not (n == int(n) and 2 <= n <= 1000 and lo < hi):
            raise InputError("--grid", args.grid, "LO < HI and a whole number N of values from 2 to 1,000")
        low, high, open_low, words = _GRID_RANGE[args.learn[0]]
        if (lo <= low if open_low else lo < low) or hi > high:
            raise InputError("--grid", args.grid, f"{args.learn[0]} takes only {words}; give LO and HI inside that")


def _cmd_fit(args) -> int:
    import dataclasses

    from .. import models
    from ..output import write_json
    from ..world import Episode

    _check_fit_args(args)
    eps = [Episode.load(p) for p in args.episodes]
    spec = models.make(args.model, belief=args.belief, likelihood=args.likelihood, rationality=args.rationality)
    res = models.fit(spec, eps, args.learn, max_iter=args.max_iter, progress=True)
    out = {**{k: v for k, v in dataclasses.asdict(res).items() if k != "trace"},
           "model": {"perspective": args.model, "belief": args.belief, "likelihood": args.likelihood,
                     "rationality": args.rationality}, "episodes": [str(p) for p in args.episodes]}
    if args.grid is not None:
        import numpy as np

        lo, hi, n = args.grid
        values = np.linspace(lo, hi, int(n))
        out["profile"] = {"values": values.tolist(),
                          "log_likelihood": models.profile(spec, eps, args.learn[0], values, progress=True,
                                                            workers=args.workers, scheduler=args.scheduler).tolist()}
    if args.out:
        write_json(args.out, out)
    for k, v in res.estimate.items():
        print(f"{k} = {v:.4f} (s.e. {res.se[k]:.4f})")
    print(f"log likelihood {res.log_likelihood:.4f} over {res.n_actions} actions in {res.n_episodes} episodes; "
          f"{res.iterations} evaluations, {res.seconds:.1f} s" + (f"; wrote {args.out}" if args.out else ""))
    if not res.converged:
        print("warning: the optimiser stopped before the gradient vanished (a setting at its bound?)", file=sys.stderr)
    return 0


# ---------------------------------------------------------------------- plot
def add_plot(sub) -> None:
    s = sub.add_parser("plot", help="plot posterior CSVs (probability curves) to a PNG")
    s.add_argument("posterior", nargs="+", help="posterior CSVs written by `publicself infer`")
    s.add_argument("--out", help="figure to write; its suffix picks the format, e.g. .png or .pdf "
                                 "(default: a .png next to the first CSV)")
    s.set_defaults(func=_cmd_plot)


def _made_by(csv_path) -> str:
    """`` (model, belief, engine[, pooled over N runs])`` from the record ``infer`` wrote beside the
    CSV (:func:`_provenance`), or nothing where there is none or it cannot be read (it is optional)."""
    import json

    try:
        rec = json.loads(Path(_provenance_path(csv_path)).read_text(encoding="utf-8"))
        m = rec["model_and_engine"]
        words = [str(m["perspective"]), str(m["belief"]), str(m["engine"])]
        if m.get("pooled_runs"):
            words.append(f"pooled over {int(m['pooled_runs'])} runs")
    except (OSError, ValueError, KeyError, TypeError):
        return ""
    return f" ({', '.join(words)})"


def _cmd_plot(args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import numpy as np

    from ..inference.posterior_csv import read_posterior_columns  # numpy only: no pandas, torch or Pyro
    from ..world.render import check_figure_path, save_figure

    out = args.out or str(Path(args.posterior[0]).with_suffix(".png"))
    check_writable(check_figure_path(out, "--out"), "--out")
    frames = [read_posterior_columns(path) for path in args.posterior]  # every file checked before drawing
    fig, ax = plt.subplots(figsize=(6.5, 3.2))
    for path, df in zip(args.posterior, frames):
        name = Path(path).stem + _made_by(path)
        line, = ax.plot(df["t"], df["p_apple"], label=f"{name}: P(apple)")
        se = np.nan_to_num(df["se"], nan=0.0) if "se" in df else None
        if se is not None and (se > 0).any():
            ax.fill_between(df["t"], np.clip(df["p_apple"] - 3 * se, 0, 1), np.clip(df["p_apple"] + 3 * se, 0, 1),
                            color=line.get_color(), alpha=0.25, lw=0, label=f"{name}: +/- 3 MC s.e.")
        ax.plot(df["t"], df["p_pear"], ls="--", label=f"{name}: P(pear)")
        bad = np.flatnonzero(df["unresolved"] > 0) if "unresolved" in df else []
        if len(bad):  # the steps not decided, as Posterior.plot marks them
            ax.scatter(df["t"][bad], df["p_apple"][bad], marker="x", color="k", s=20, zorder=5,
                       label=f"{name}: unresolved")
    ax.set(xlabel="step t", ylabel="probability", ylim=(-0.02, 1.02))
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, out, dpi=120)
    print(f"wrote {out}")
    return 0
