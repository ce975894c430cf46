"""The ``showing`` command: Ho et al.'s (2016, 2018) showing-vs-doing data against the doing and
showing actors and the naive and sophisticated observers (data read from ``--data``, never shipped)."""

from __future__ import annotations

from ..output import check_folder_writable
from ._args import add_cluster_flags, whole_number


def add_showing(sub) -> None:
    s = sub.add_parser("showing", help="Ho et al. (2016, 2018) showing vs doing: the doing and showing actors "
                       "and the naive and sophisticated observers against people (data read from --data, never "
                       "shipped)")
    s.add_argument("--data", required=True, help="the ho2016 data folder (teaching_trials.csv, "
                   "teaching_participants.csv, learning_responses.csv, grids.json)")
    s.add_argument("--out", default="showing", help="folder to write (replaced whole; default showing)")
    s.add_argument("--horizon", type=whole_number(1, 8, "a search depth in moves"), default=6,
                   help="moves the showing actor searches exactly (default 6; beyond it the task value alone)")
    s.add_argument("--participants", type=whole_number(1, 29, "a number of teachers per condition"), default=None,
                   help="use only the first N teachers of each condition (default all 29; for quick checks)")
    s.add_argument("--simulated", type=whole_number(0, 100, "a number of simulated teachers per model"), default=10,
                   help="simulated teachers per model, each demonstrating every rf once, summarised beside people's "
                        "table (a) (default 10; 0: none)")
    add_cluster_flags(s)  # the showing actor's search, one task per (belief weight, rf)
    s.set_defaults(func=_cmd_showing)


def _cmd_showing(args) -> int:
    from ..worlds.showing import load
    from ..worlds.showing.report import verdicts
    from ..worlds.showing.study import FILES, run_showing

    data = load(args.data)  # a missing or malformed data file fails before anything is written
    check_folder_writable(args.out, "--out", known=FILES)
    res = run_showing(data, args.out, participants=args.participants, horizon=args.horizon,
                      simulated=args.simulated, workers=args.workers, scheduler=args.scheduler)
    nll = res["demonstrators"]["nll_per_demonstration"]
    print("held-out NLL per demonstration (original in brackets):")
    for m, e in nll.items():
        print(f"  {m:8s} do-demos {e['do']['mean']:.2f} [{e['do']['original']:.2f}]   "
              f"show-demos {e['show']['mean']:.2f} [{e['show']['original']:.2f}]")
    dm = res["demonstrators"]
    print(f"show participants better fit by showing: {dm['better_fit_by_own_model']['show']['share']:.3f}; "
          f"AUC show vs do: {dm['auc_llr_show_vs_do']:.3f}")
    for v in verdicts(res):
        print(f"  {v}")
    print(f"wrote {args.out}/" + ", ".join(FILES) + f" in {res['timing_s']['total']:.0f} s")
    return 0
