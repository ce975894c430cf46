"""The human study's commands: ``experiment build/serve/export``, ``compare`` and
``synthetic-judgments``."""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from ..output import check_folder_writable, check_writable
from ._args import SEED, add_cluster_flags, add_model_flags, finite_number, whole_number

EPISODE_FILE = "FILE.json"


# ---------------------------------------------------------------------- experiment build/serve/export
def add_experiment(sub) -> None:
    e = sub.add_parser("experiment", help="the paper's human study: build the browser experiment, serve it, export "
                                          "the judgments",
                       description="The paper's human study (section 5): participants watch episodes from the "
                                   "observer's view and answer at every frame how likely the robot wants an apple.")
    esub = e.add_subparsers(dest="experiment_command", required=True, metavar="{build,serve,export,import}")
    s = esub.add_parser("build", help="write the experiment site: frames, manifest, the jsPsych page")
    s.add_argument("--out", required=True, help="folder to write (replaced whole if it holds an earlier site)")
    s.add_argument("--episodes", nargs="+", metavar=EPISODE_FILE,
                   help="episode files to show besides the six shipped ones")
    s.add_argument("--no-shipped", action="store_true", help="show only the --episodes, not the six shipped episodes")
    s.add_argument("--target", choices=["site", "jatos"], default="site",
                   help="site (default): a folder to serve or host; jatos: a JATOS study archive (--out STUDY.jzip) "
                        "whose page submits through jatos.js")
    s.add_argument("--config", metavar="STUDY.json", default=None,
                   help="the study configuration: consent text, comprehension questions, end questions, debrief, "
                        "completion URL or code, minimum time per frame (see docs/human-study.md; defaults without)")
    s.set_defaults(func=_cmd_experiment_build)
    s = esub.add_parser("serve", help="serve a site on 127.0.0.1 and store every trial in SQLite")
    s.add_argument("site", help="a folder written by `publicself experiment build`")
    s.add_argument("--db", required=True, help="SQLite file to store the trials in (created if missing)")
    s.add_argument("--port", type=whole_number(0, 65535, "a port number (0: any free port)"), default=8000,
                   help="port on 127.0.0.1 (default 8000; 0 picks a free one and prints it)")
    s.add_argument("--base-path", default="", metavar="/PREFIX",
                   help="behind a reverse proxy that keeps a path prefix (e.g. /robot-study): the prefix the study is "
                        "served under (the server binds 127.0.0.1 only; the proxy is what participants reach)")
    s.set_defaults(func=_cmd_experiment_serve)
    s = esub.add_parser("export", help="write the stored judgments as a tidy CSV")
    s.add_argument("--db", required=True, help="the SQLite file `serve` wrote")
    s.add_argument("--out", required=True, help="CSV to write")
    s.add_argument("--practice", action="store_true", help="write the practice trials instead (never mixed with the data)")
    s.add_argument("--sessions", action="store_true", help="write the session events instead (consent, comprehension, "
                   "end questions, platform ids, completion), one row per field")
    s.set_defaults(func=_cmd_experiment_export)
    s = esub.add_parser("import", help="merge a judgments CSV the page saved (offline or on a static host) into a "
                                       "study database, idempotently")
    s.add_argument("judgments", help="the CSV the experiment page saved (publicself_ID_SEED.csv)")
    s.add_argument("--db", required=True, help="the study database (created if missing)")
    s.add_argument("--site", required=True, help="the site the participant ran (its episodes and steps are checked)")
    s.set_defaults(func=_cmd_experiment_import)


def _cmd_experiment_build(args) -> int:
    from ..study import build_site

    key: dict = {}
    if args.target == "jatos":
        from ..study.jatos import build_jatos

        jas = build_jatos(args.out, args.episodes or (), shipped=not args.no_shipped, config=args.config, key=key)
        print(f"wrote {args.out}: a JATOS study archive ({jas['data']['dirName']}; "
              f"{', '.join(f'{n} as {i}' for i, n in key.items())}); import it in JATOS (Studies > Import)")
        return 0
    m = build_site(args.out, args.episodes or (), shipped=not args.no_shipped, key=key, config=args.config)
    names = ", ".join(f"{key[e['name']]} as {e['name']}" for e in m["episodes"])
    print(f"wrote {args.out}: {len(m['episodes'])} episodes ({names}), {m['n_trials']} trials per participant, "
          f"a practice episode of {m['practice']['n_steps']} frames; open {Path(args.out) / 'index.html'} offline "
          f"or run `publicself experiment serve {args.out} --db study.sqlite`")
    return 0


def _cmd_experiment_serve(args) -> int:
    from ..study.server import serve

    serve(args.site, args.db, args.port, base_path=args.base_path)
    return 0


def _cmd_experiment_export(args) -> int:
    from ..errors import InputError
    from ..study import export_csv

    if args.sessions:
        from ..study.sessions import export_sessions

        if args.practice:
            raise InputError("--sessions", True, "write the sessions or the practice trials, not both at once")
        n = export_sessions(args.db, args.out)
        print(f"wrote {args.out}: {n} session fields (participant, event, field, value, received_at)")
        return 0
    n = export_csv(args.db, args.out, practice=args.practice)
    what = "practice trials" if args.practice else "judgments"
    print(f"wrote {args.out}: {n} {what} (participant, episode, step, p_apple, rt_ms, order, ...)")
    return 0


def _cmd_experiment_import(args) -> int:
    from ..study.importing import import_csv

    res = import_csv(args.judgments, args.db, args.site)
    print(f"imported {args.judgments} into {args.db}: {res['stored']} new judgments, {res['repeats']} already there")
    return 0


# ---------------------------------------------------------------------- compare
def add_compare(sub) -> None:
    s = sub.add_parser("compare", help="people's judgments (a CSV) against every model variant: r per type and "
                                       "episode, curves, reliability, ranking, report",
                       description="Line judgments (CSV columns participant, episode, step, p_apple) up with the "
                                   "posteriors of PublicSelf, BToM and PrivateSelf in both belief modes; write "
                                   "summary.json, a ranking, figures and a report to --out. See "
                                   "ppl_publicself/study/compare/ for the definitions.")
    s.add_argument("judgments", help="judgments CSV: participant, episode, step (posterior row t), p_apple in [0, 1]")
    s.add_argument("--out", default="comparison", help="folder to write (replaced whole; default comparison)")
    s.add_argument("--episodes", nargs="+", metavar=EPISODE_FILE,
                   help="episode files the judgments refer to, besides the six shipped ones")
    s.add_argument("--models", nargs="+", metavar="MODEL/BELIEF",
                   help="variants to compare (default all six: publicself, btom, privateself x deterministic, "
                        "probabilistic)")
    s.add_argument("--no-exclude", dest="exclude", action="store_false",
                   help="turn the exclusion rules off (default on: drop participants whose mean |p - 0.5| before the "
                        "observer sees any action exceeds --exclude-threshold, who answer faster than --min-rt-ms, "
                        "or, with --sessions, who failed the comprehension or an attention check)")
    s.add_argument("--sessions", default=None, metavar="SESSIONS.csv",
                   help="the session events (`publicself experiment export --sessions`): exclude participants who "
                        "failed the comprehension check or an attention check")
    s.add_argument("--min-rt-ms", type=finite_number(0.0, 60_000.0, "a median reaction time in ms from 0 to 60,000"),
                   default=None, help="the speeding rule: exclude participants whose median reaction time is below "
                                      "this (default 300 ms; 0 turns the rule off)")
    s.add_argument("--exclude-threshold", type=finite_number(0.0, 0.5, "a number from 0 to 0.5"), default=0.2,
                   help="the exclusion rule's threshold (default 0.2)")
    s.add_argument("--fit", action="store_true",
                   help="also fit settings on a grid by leave-one-episode-out cross-validation (held-out figures only)")
    s.add_argument("--grid", nargs="+", metavar="NAME=V1,V2,...",
                   help="the fit's grid (implies --fit; default rationality=0.25,0.5,1,2,4); names: rationality, "
                        "p_detect, q_away, prior_apple")
    s.add_argument("--fit-score", choices=["mse", "r"], default="mse",
                   help="what the fit maximises on the training episodes: -mean squared error (default) or pooled r")
    add_model_flags(s, likelihood="pi_meta", settings=True, particles=2000,
                    rationality="the models' rationality (default 1; the fit's starting point for other settings)",
                    particles_help="SIS particles of probabilistic beliefs (default 2000)")
    s.add_argument("--bootstrap", type=whole_number(10, 1_000_000, "a number of resamples"), default=1000,
                   help="bootstrap resamples of the participants (default 1000)")
    s.add_argument("--splits", type=whole_number(1, 1_000_000, "a number of splits"), default=200,
                   help="random halves for the split-half reliability (default 200)")
    s.add_argument("--seed", type=SEED, default=0, help="seed of SIS, the bootstrap and the splits")
    add_cluster_flags(s)
    s.set_defaults(func=_cmd_compare)


def _variants(texts):
    from ..study.compare import VARIANTS, parse_variant

    return VARIANTS if not texts else [parse_variant(t) for t in texts]


def _print_comparison(res) -> None:
    """What ``compare`` prints: the data, the exclusions, the reliability and the rankings."""
    print(f"data: {res['data']['text']}")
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


def _cmd_compare(args) -> int:
    """``publicself compare``: judgments against every model variant (ppl_publicself.study.compare)."""
    from ..study.compare import COMPARISON_FILES, Settings, compare, load_episodes

    check_folder_writable(args.out, "--out", known=COMPARISON_FILES)  # before the work
    eps = load_episodes(args.episodes or ())
    settings = Settings(rationality=args.rationality, p_detect=args.p_detect, q_away=args.q_away,
                        prior_apple=args.prior_apple)
    res = compare(args.judgments, args.out, episodes=eps, variants=_variants(args.models), settings=settings,
                  likelihood=args.likelihood, particles=args.particles, seed=args.seed, exclude=args.exclude,
                  exclude_threshold=args.exclude_threshold, bootstrap=args.bootstrap, splits=args.splits,
                  fit=args.fit or bool(args.grid), grid=args.grid, fit_score=args.fit_score, workers=args.workers,
                  scheduler=args.scheduler, sessions=args.sessions,
                  **({} if args.min_rt_ms is None else {"min_rt_ms": args.min_rt_ms}))
    _print_comparison(res)
    print(f"wrote {args.out}/report.md, report.html, summary.json, ranking.csv and figures/ in {res['wall_time_s']:.0f} s")
    return 0


# ---------------------------------------------------------------------- synthetic-judgments
def add_synthetic_judgments(sub) -> None:
    s = sub.add_parser("synthetic-judgments", help="SYNTHETIC participants drawn from one model variant, as a "
                                                   "judgments CSV labelled source=synthetic")
    add_model_flags(s, model="publicself", belief="deterministic", likelihood="pi_meta", settings=True, particles=2000)
    s.add_argument("--participants", type=whole_number(1, 100_000, "a number of participants"), default=20,
                   help="synthetic participants to draw (default 20)")
    s.add_argument("--noise", type=finite_number(0.0, 10.0, "a standard deviation from 0 to 10"), default=0.1,
                   help="SD of the Gaussian noise added to the model's P(apple) (default 0.1)")
    s.add_argument("--noise-space", choices=["probability", "logit"], default="probability",
                   help="add the noise to the probability (then clip to [0, 1]; default) or to its logit")
    s.add_argument("--responder", choices=["model", "random"], default="model",
                   help="model (default): noisy model answers; random: uniform answers, ignoring the model")
    s.add_argument("--episodes", nargs="+", metavar=EPISODE_FILE, help="episode files to add to the six shipped ones")
    s.add_argument("--only-given", action="store_true", help="use only the --episodes files, not the shipped ones")
    s.add_argument("--seed", type=SEED, default=0, help="seed of the noise, the episode orders and SIS")
    s.add_argument("--out", required=True, help="judgments CSV to write")
    s.set_defaults(func=_cmd_synthetic_judgments)


def _cmd_synthetic_judgments(args) -> int:
    """``publicself synthetic-judgments``: synthetic participants drawn from one model variant."""
    from ..study.compare import load_episodes, parse_variant
    from ..study.synthetic import synthetic_judgments, write_judgments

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
