"""The paper's commands: ``reproduce``, ``study``, ``foodtrucks`` and ``demo``."""

from __future__ import annotations

from pathlib import Path

from ..output import check_folder_writable
from ._args import MAX_PER_TYPE, SEED, add_cluster_flags, add_model_flags, whole_number

REPRODUCTION_PARTICLES = 2000  # the reproduction's starting SIS particles, the engine's default (ppl_publicself.paper.reproduce)

#: what ``publicself demo`` writes into its folder; an earlier demo folder holding only these is replaced
DEMO_FILES = ("world.png", "blind_pi_a.gif", "report.md", "report.html", "claims.json", "figures", "posteriors")


def _study_table() -> str | None:
    """The shipped study's table (Markdown) for the report, if the package ships ``study.csv``."""
    study_csv = Path(__file__).parent.parent / "paper" / "study.csv"
    if not study_csv.is_file():
        return None
    import pandas as pd

    from ..paper.observer_study import study_table_md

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


# ---------------------------------------------------------------------- reproduce
def add_reproduce(sub) -> None:
    s = sub.add_parser("reproduce", help="the paper's six episodes under every model: figures and a claims report")
    s.add_argument("--out", default="reproduction", help="folder to write (replaced whole; default reproduction)")
    add_model_flags(s, likelihood="pi_meta", rationality=None, particles=REPRODUCTION_PARTICLES,
                    particles_help=f"SIS particles to start from for probabilistic beliefs (default "
                                   f"{REPRODUCTION_PARTICLES})")
    s.add_argument("--seed", type=SEED, default=0, help="seed of the SIS runs")
    s.set_defaults(func=_cmd_reproduce)


def _cmd_reproduce(args) -> int:
    from ..paper.reproduce import REPRODUCTION_FILES, reproduce

    check_folder_writable(args.out, "--out", known=REPRODUCTION_FILES)
    res = reproduce(args.out, likelihood=args.likelihood, particles=args.particles, seed=args.seed,
                    study_table=_study_table())
    _print_reproduction(res, args.out)
    return 0


# ---------------------------------------------------------------------- study
def add_study(sub) -> None:
    s = sub.add_parser("study", help="simulated-observer study: PublicSelf against BToM on random episodes")
    s.add_argument("--per-type", type=whole_number(1, MAX_PER_TYPE, "a number of episodes per type"), default=200,
                   help="random episodes of each type (default 200)")
    add_model_flags(s, likelihood=None, rationality=None, particles=2000)
    s.add_argument("--seed", type=SEED, default=0, help="seed of the SIS runs (episode i uses seed + i)")
    s.add_argument("--out", default="study", help="folder to write (replaced whole; default study)")
    add_cluster_flags(s)
    s.set_defaults(func=_cmd_study)


def _cmd_study(args) -> int:
    from ..paper.observer_study import STUDY_FILES, run_study, study_table_md

    check_folder_writable(args.out, "--out", known=STUDY_FILES)
    res = run_study(args.per_type, particles=args.particles, seed=args.seed, out=args.out, workers=args.workers,
                    scheduler=args.scheduler)
    print(study_table_md(res["rows"]))
    for r in res["retried"]:
        print(f"note: SIS lost every hypothesis on episode seed {r['seed']} ({r['perspective']}); {r['rerun']}")
    print(f"wrote {args.out}/study.csv, study_pairs.csv, study.png")
    return 0


# ---------------------------------------------------------------------- foodtrucks
def add_foodtrucks(sub) -> None:
    s = sub.add_parser("foodtrucks", help="Baker et al. (2017) food trucks: BToM, PublicSelf and alternatives "
                       "against people (data read from --data, never shipped)")
    s.add_argument("--data", required=True, help="a clone of clbaker/BToM, or a folder holding its .mat files")
    s.add_argument("--out", default="foodtrucks", help="folder to write (replaced whole; default foodtrucks)")
    s.add_argument("--splits", type=whole_number(1, 100_000, "a number of cross-validation splits"), default=200,
                   help="random cross-validation splits of the scenarios (default 200)")
    s.add_argument("--seed", type=SEED, default=0, help="seed of the cross-validation splits")
    add_cluster_flags(s)
    s.set_defaults(func=_cmd_foodtrucks)


def _cmd_foodtrucks(args) -> int:
    from ..worlds.foodtrucks.paper import FILES, run_foodtrucks, table_md
    from ..worlds.foodtrucks.data import load

    data = load(args.data)  # a missing or malformed data file fails before anything is written
    data.scenarios, data.human()
    check_folder_writable(args.out, "--out", known=FILES)
    res = run_foodtrucks(args.data, args.out, splits=args.splits, seed=args.seed, workers=args.workers,
                         scheduler=args.scheduler)
    print(table_md(res))
    worst = max((a["max_abs_diff"] for a in res["agreement"]), default=float("nan"))
    print(f"largest difference from Baker's shipped predictions (every beta): {worst:.2g}")
    t = res["timing"]
    print(f"{t['scenarios']} scenarios x {t['betas']} betas x {len(t['models'])} models in {t['seconds']:.1f} s")
    print(f"wrote {args.out}/" + ", ".join(FILES))
    return 0


# ---------------------------------------------------------------------- demo
def add_demo(sub) -> None:
    s = sub.add_parser("demo", help="the main job on shipped defaults (the paper's reproduction)")
    s.add_argument("--out", default="demo_out", help="folder to write (replaced whole; default demo_out)")
    s.add_argument("--seed", type=SEED, default=0, help="seed of the SIS runs")
    s.set_defaults(func=_cmd_demo)


def _cmd_demo(args) -> int:
    """The main job: the paper's reproduction on shipped defaults, plus a picture of the world,
    written aside and swapped in whole (an interrupted demo leaves an earlier one as it was)."""
    from ..output import output_folder
    from ..paper.episodes import shipped_episode
    from ..paper.reproduce import reproduce_into
    from ..world import render
    from . import render_episode  # through the package, where a test may replace it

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
