"""Probabilistic-mode inference over a seeded distribution of full-world episodes: agreement
across SIS seeds, flags, gaps to exact enumeration, and cost per step.

    python benchmarks/sweep.py [--per-cell 5] [--seeds 10] [--perspectives privateself btom publicself]
        [--rationality 1] [--first N (episodes)] [--episodes NAME ...] [--max-states 300000 (0: no exact runs)]
        [--workers 2 | --scheduler ADDRESS] [--save sweep.json] [--engine KEY=VALUE ...] [--start 100000]

The episodes come from :func:`ppl_publicself.paper.episodes.sweep_episodes` (a seed rule, not a
choice: per type and shipped policy, the first ``--per-cell`` scenario seeds from ``--start``
(100,000) whose rollout the package's classifier gives that type), 30 by default; another
``--start`` gives fresh episodes of the same rule, for a check on episodes nobody has looked at.
A run with ``--start`` or ``--engine`` writes its tables beside the records (``sweep_start400000.md``,
``sweep_probe.md``), never over the defaults' own. For every episode, perspective
and SIS seed it runs the default :class:`~ppl_publicself.inference.SIS` (``--engine`` overrides
its settings) and, where it fits in ``--max-states`` states, exact enumeration. It prints:

* agreement: over (episode, step) cells, the count where two seeds differ by more than 0.1 while
  both report an error below 0.01 (confidently contradicting each other); the count where some
  pair of seeds is outside ``3 sqrt(e_i**2 + e_j**2) + 0.01`` and neither seed flags the step
  (unexplained disagreement); and the share of cells some seed flags unresolved;
* exact: per run, ``max_t |SIS - exact| - 3 se_t - 0.01`` (positive: outside the band), the
  largest gap and how many episodes exact reached;
* cost: median, 90th percentile and worst ms/step per perspective (each run's time over its steps),
  with the ratio to a bare batched ``pi_meta`` forward over ``2 x particles`` rows.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _common import engine_settings, machine, median_time, report, table  # noqa: E402

_EPISODES = None


def _episodes(per_cell, start=None):
    """The sweep's episodes (``per_cell`` per type and policy, scenario seeds from ``start``), or the
    six shipped ones (``per_cell=0``)."""
    global _EPISODES
    if _EPISODES is None:
        from ppl_publicself.paper.episodes import SHIPPED, SWEEP_START, shipped_episode, sweep_episodes

        _EPISODES = [shipped_episode(n) for n in SHIPPED] if per_cell == 0 else \
            sweep_episodes(per_cell, start=SWEEP_START if start is None else start)
    return _EPISODES


def _task(args):
    import torch

    from ppl_publicself import inference, models

    torch.set_num_threads(1)
    kind, i, ep, persp, beta, seed, engine_kw, max_states = args  # the episode travels with its task
    spec = models.make(persp, belief="probabilistic", rationality=beta)
    t0 = time.perf_counter()
    try:
        if kind == "exact":
            post = inference.infer(ep, spec, inference.Enumeration(draws=0, max_states=max_states))
        else:
            post = inference.infer(ep, spec, inference.SIS(seed=seed, draws=0, **engine_kw))
    except inference.InferenceError as e:
        return {"kind": kind, "i": i, "persp": persp, "beta": beta, "seed": seed, "error": str(e)}
    dt = time.perf_counter() - t0
    return {"kind": kind, "i": i, "persp": persp, "beta": beta, "seed": seed, "s": dt, "p": post.p_apple.tolist(),
            "se": post.mc_se.tolist(), "unresolved": post.unresolved.astype(int).tolist(),
            "particles": (post.particles.tolist() if post.particles is not None else None),
            "states": post.n_states.tolist(), "name": ep.meta["name"]}


def analyse(results: list[dict], *, seeds_needed: int = 2) -> dict:
    """Agreement, flag and exact-gap counts from the runs of :func:`_task` (see the module doc)."""
    runs, exact = {}, {}
    for r in results:
        if "error" in r:
            if r["kind"] == "exact":
                exact[(r["i"], r["persp"], r["beta"])] = None
            continue
        key = (r["i"], r["persp"], r["beta"])
        if r["kind"] == "exact":
            exact[key] = np.array(r["p"])
        else:
            runs.setdefault(key, []).append(r)
    out = {"cells": 0, "confident_contradictions": 0, "unexplained": 0, "flagged_cells": 0, "pairs_outside": 0,
           "exact_runs": 0, "exact_reached": 0, "exact_outside": 0, "exact_max_gap": 0.0, "exact_steps": 0,
           "exact_steps_outside": 0, "final_side_split": 0, "final_side_split_unflagged": 0}
    per_p: dict = {}  # perspective -> [cells, flagged cells]
    for key, rs in runs.items():
        if len(rs) < seeds_needed:
            continue
        p = np.array([r["p"] for r in rs])
        e = np.array([r["se"] for r in rs])
        f = np.array([r["unresolved"] for r in rs]).astype(bool)
        S, T = p.shape
        out["cells"] += T
        out["flagged_cells"] += int(f.any(0).sum())
        per_p.setdefault(key[1], [0, 0])
        per_p[key[1]][0] += T
        per_p[key[1]][1] += int(f.any(0).sum())
        conf = np.zeros(T, bool)
        unexp = np.zeros(T, bool)
        for a in range(S):
            for b in range(a + 1, S):
                d = np.abs(p[a] - p[b])
                conf |= (d > 0.1) & (e[a] < 0.01) & (e[b] < 0.01)
                outside = d > 3 * np.sqrt(e[a] ** 2 + e[b] ** 2) + 0.01
                out["pairs_outside"] += int(outside.sum())
                unexp |= outside & ~f[a] & ~f[b]
        out["confident_contradictions"] += int(conf.sum())
        out["unexplained"] += int(unexp.sum())
        side = p[:, -1] > 0.5
        if side.any() and not side.all():
            out["final_side_split"] += 1
            if not f[:, -1].all():
                out["final_side_split_unflagged"] += 1
        if key in exact:
            out["exact_runs"] += 1
            if exact[key] is not None:
                out["exact_reached"] += 1
                gap = np.abs(p - exact[key][None])
                bad = gap > 3 * e + 0.01
                out["exact_max_gap"] = max(out["exact_max_gap"], float(gap.max()))
                out["exact_steps"] += gap.size
                out["exact_steps_outside"] += int(bad.sum())
                out["exact_outside"] += int(bad.any())
    for persp, (cells, flagged) in sorted(per_p.items()):
        out[f"flagged_share_{persp}"] = flagged / cells if cells else float("nan")
    return out


def cost_table(results, bare_ms) -> list[list[str]]:
    rows = []
    for persp in sorted({r["persp"] for r in results}):
        for kind in ("sis", "exact"):
            rs = [r for r in results if r["persp"] == persp and r["kind"] == kind and "error" not in r]
            if not rs:
                continue
            ms = np.array([1e3 * r["s"] / len(r["p"]) for r in rs])
            n_top = [max(r["particles"]) if r.get("particles") else 0 for r in rs]
            ratio = np.array([m / bare_ms(2 * n) for m, n in zip(ms, n_top)]) if kind == "sis" else None
            rows.append([persp, kind, str(len(rs)), f"{np.median(ms):.1f}", f"{np.percentile(ms, 90):.1f}",
                         f"{ms.max():.1f}", f"{np.median(ratio):.0f}x" if ratio is not None else ""])
    return rows


_COST_HEADER = ["perspective", "engine", "runs", "median ms/step", "90th pct ms/step", "worst ms/step",
                "median ratio to bare pi_meta forward"]
_BARE: dict = {}


def _bare_ms(n: int) -> float:
    """Milliseconds of one batched forward of the shipped ``pi_meta`` over ``n`` feature rows."""
    import torch

    from ppl_publicself.policies.features import feature_dim
    from ppl_publicself.policies.likelihood import get_likelihood

    if n not in _BARE:
        torch.set_num_threads(1)
        lik = get_likelihood("pi_meta")
        x = torch.randn(n, feature_dim())
        _BARE[n] = 1e3 * median_time(lambda: lik(x), 5, number=10)
    return _BARE[n]


def _suffix(per_cell: int, rationality: float, start: int | None = None, probe: bool = False) -> str:
    """The results file's suffix: ``_shipped`` for the six shipped episodes, ``_rationality2`` etc.
    away from rationality 1, ``_start400000`` for episodes from another seed start and ``_probe``
    for settings other than the defaults (so that one run's table never overwrites another's)."""
    from ppl_publicself.paper.episodes import SWEEP_START

    fresh = per_cell and start is not None and int(start) != SWEEP_START
    return (("" if per_cell else "_shipped") + (f"_start{int(start)}" if fresh else "")
            + ("" if float(rationality) == 1.0 else f"_rationality{rationality:g}") + ("_probe" if probe else ""))


def _title(a: dict, results: list[dict], wall: float | None, source: str = "") -> str:
    """The table's first line from the run's arguments ``a`` (``vars(args)``, as saved)."""
    n_eps = len({r["i"] for r in results})
    where = "cluster" if a.get("scheduler") else f"{a.get('workers', a.get('procs'))}"
    start = f" (scenario seeds from {a['start']})" if a.get("start") is not None else ""
    return (f"{n_eps} episodes{start} x {len(a.get('perspectives', []))} perspectives, rationality {a.get('rationality', 1.0):g}, "
            f"SIS seeds 0..{a.get('seeds', 10) - 1}, settings {a.get('engine') or 'default'}; {machine()}; {where} workers"
            + ("" if wall is None else f", {wall:.0f} s") + source)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--per-cell", type=int, default=5, help="episodes per (type, policy); 0: the six shipped episodes")
    ap.add_argument("--first", type=int, default=None, help="only the first N episodes of the sweep")
    ap.add_argument("--every", type=int, default=1, help="every k-th episode of the sweep (10 of 30: --every 3)")
    ap.add_argument("--episodes", nargs="*", default=None, help="only the episodes of these names (e.g. misleading_pi_p)")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--perspectives", nargs="*", default=["privateself", "btom", "publicself"])
    ap.add_argument("--rationality", type=float, default=1.0)
    ap.add_argument("--max-states", type=int, default=300_000)
    ap.add_argument("--workers", type=int, default=2, help="a local Dask cluster of this many processes (default 2; 0: this process)")
    ap.add_argument("--scheduler", default=None, help="an existing Dask cluster's scheduler address or file")
    ap.add_argument("--engine", nargs="*", default=[], help="SIS settings, KEY=VALUE (Python literals)")
    ap.add_argument("--save", default=None, help="write every run to this JSON file")
    ap.add_argument("--analyse", default=None, help="only print the tables of a saved JSON file")
    ap.add_argument("--start", type=int, default=None, help="the scenario seed the episode rule starts from "
                    "(default 100,000, the sweep's own; another start gives fresh episodes)")
    args = ap.parse_args()
    import torch

    from ppl_publicself.parallel import map_tasks

    torch.set_num_threads(1)  # as every task runs (the machine line reports this process's setting)
    if args.analyse:
        saved = json.loads(Path(args.analyse).read_text())
        a = saved["args"]
        report(__file__, _title(a, saved["results"], saved.get("wall_s"), f"; analysed from {args.analyse}"),
               table([[k, f"{v:.4f}" if isinstance(v, float) else str(v)] for k, v in analyse(saved["results"]).items()],
                     ["measure", "value"]),
               table(cost_table(saved["results"], _bare_ms), _COST_HEADER),
               suffix=_suffix(a.get("per_cell", 5), a.get("rationality", 1.0), a.get("start"), bool(a.get("engine"))))
        return
    engine_kw = engine_settings(args.engine)
    if args.start is not None and args.start < 0:
        ap.error(f"--start: {args.start} is not a scenario seed; give a whole number >= 0 (the sweep's own is 100000)")
    if args.start is not None and args.per_cell == 0:
        ap.error(f"--start {args.start}: the six shipped episodes (--per-cell 0) have no seed rule to start; "
                 "give --per-cell 1 or more, or leave --start out")
    eps = _episodes(args.per_cell, args.start)
    idx = list(range(len(eps)))[:: args.every][: args.first]
    if args.episodes:
        names = [e.meta.get("name") for e in eps]
        unknown = sorted(set(args.episodes) - set(names))
        if unknown:
            ap.error(f"--episodes: no episode named {', '.join(unknown)} here (these are: {', '.join(names)})")
        idx = [i for i in idx if names[i] in args.episodes]
    tasks = [("exact", i, eps[i], p, args.rationality, 0, engine_kw, args.max_states)
             for i in idx for p in args.perspectives if args.max_states > 0]
    tasks += [("sis", i, eps[i], p, args.rationality, s, engine_kw, args.max_states)
              for i in idx for p in args.perspectives for s in range(args.seeds)]
    t0 = time.perf_counter()
    done = []

    def save_so_far(i, r):  # what is done so far, should the sweep be stopped
        done.append(r)
        if args.save and len(done) % 20 == 0:
            Path(args.save).write_text(json.dumps({"args": vars(args), "results": done}))

    workers = None if args.scheduler or args.workers == 0 else args.workers  # 0: this process
    results = map_tasks(_task, tasks, workers=workers, scheduler=args.scheduler, desc="sweep", on_done=save_so_far)
    wall = time.perf_counter() - t0
    if args.save:
        Path(args.save).write_text(json.dumps({"args": vars(args), "results": results, "wall_s": wall}))
    a = analyse(results)
    title = _title(vars(args), results, wall)
    suffix = _suffix(args.per_cell, args.rationality, args.start, bool(engine_kw))
    cost = table(cost_table(results, _bare_ms), _COST_HEADER)
    report(__file__, title, table([[k, f"{v:.4f}" if isinstance(v, float) else str(v)] for k, v in a.items()],
                                  ["measure", "value"]), cost, suffix=suffix)
    if suffix == "":  # the cost table alone, for the README (the main sweep's only)
        report(__file__, title, cost, suffix="_cost")


if __name__ == "__main__":
    main()
