"""SIS against exact enumeration on the sweep's larger episodes: the (episode, perspective) runs
whose exact answer did not fit in the sweep's ``--max-states``, enumerated here up to a larger bound.

    python benchmarks/sweep_exact.py --sweep sweep.json [--max-states 2000000] [--exact exact.json]

``--sweep`` is a JSON written by ``benchmarks/sweep.py --save``. Every run whose exact try failed
there is enumerated again (one process, one torch thread, the shortest episodes first), and the
answers are saved to ``--exact`` as they come (an existing file is read back and only the missing
runs are computed, so an interrupted run goes on where it stopped). It prints, per run that exact
reached, the steps where some SIS seed lies outside ``3 se + 0.01`` of exact, split by whether that
seed flagged the step unresolved, and the largest gaps; the table goes to
``benchmarks/results/sweep_exact.md``, or, for a sweep of other episodes or settings, to the name
with that sweep's own suffix (``sweep_exact_shipped.md`` for the six shipped episodes, as
``benchmarks/sweep.py`` names its tables), never over the main sweep's.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, report, table  # noqa: E402


def _todo(results: list[dict]) -> list[tuple[int, str, float]]:
    """(episode index, perspective, rationality) of the failed exact tries, shortest episode first."""
    steps = {(r["i"], r["persp"], r["beta"]): len(r["p"]) for r in results if r["kind"] == "sis" and "p" in r}
    keys = {(r["i"], r["persp"], r["beta"]) for r in results if r["kind"] == "exact" and "error" in r}
    return sorted(keys, key=lambda k: (steps.get(k, 0), k))


def enumerate_missing(results, args, saved: dict) -> dict:
    """Exact answers of the failed tries, by the sweep's own task (``sweep._task``) at the larger bound."""
    from sweep import _episodes, _task

    eps = _episodes(args.per_cell, args.start)
    for i, persp, beta in _todo(results):
        key = f"{i},{persp},{beta:g}"
        if key in saved:
            continue
        t0 = time.perf_counter()
        r = _task(("exact", i, eps[i], persp, beta, 0, {}, args.max_states))
        saved[key] = {"p": r["p"], "states": max(r["states"])} if "p" in r else {"error": r["error"]}
        saved[key].update(s=time.perf_counter() - t0, name=eps[i].meta["name"])
        print(f"{eps[i].meta['name']} {persp}: " + (f"{saved[key]['states']:,} states" if "p" in saved[key]
              else "does not fit") + f", {saved[key]['s']:.0f} s", flush=True)
        Path(args.exact).write_text(json.dumps(saved))
    return saved


def compare(results, saved: dict) -> list[list[str]]:
    rows = []
    for i, persp, beta in _todo(results):
        ex = saved.get(f"{i},{persp},{beta:g}")
        if ex is None or "p" not in ex:
            continue
        rs = [r for r in results if r["kind"] == "sis" and (r["i"], r["persp"], r["beta"]) == (i, persp, beta)]
        p = np.array([r["p"] for r in rs])
        e = np.array([r["se"] for r in rs])
        f = np.array([r["unresolved"] for r in rs]).astype(bool)
        gap = np.abs(p - np.array(ex["p"])[None])
        out = gap > 3 * e + 0.01
        rows.append([ex["name"], persp, f"{ex['states']:,}", f"{ex['s']:.0f}", str(len(rs)), str(gap.size),
                     str(int((out & ~f).sum())), str(int((out & f).sum())), f"{np.where(f, 0, gap).max():.3f}",
                     f"{gap.max():.3f}"])
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sweep", required=True, help="a JSON written by benchmarks/sweep.py --save")
    ap.add_argument("--max-states", type=int, default=2_000_000)
    ap.add_argument("--exact", default="sweep_exact.json", help="where the exact answers are kept (read back if present)")
    ap.add_argument("--saved-only", action="store_true", help="compare with the answers already in --exact, compute none")
    args = ap.parse_args()
    import torch

    torch.set_num_threads(1)  # as the enumerations run (the machine line reports this process's setting)
    saved_sweep = json.loads(Path(args.sweep).read_text())
    a = saved_sweep["args"]
    args.per_cell, args.start = a.get("per_cell", 5), a.get("start")
    results = saved_sweep["results"]
    saved = json.loads(Path(args.exact).read_text()) if Path(args.exact).is_file() else {}
    if not args.saved_only:
        saved = enumerate_missing(results, args, saved)
    rows = compare(results, saved)
    fit = sum("p" in v for v in saved.values())
    unflagged = sum(int(r[6]) for r in rows)
    title = (f"SIS ({a.get('engine') or 'default'} settings, seeds 0..{a.get('seeds', 10) - 1}, rationality "
             f"{a.get('rationality', 1.0):g}) against exact enumeration on the runs whose exact answer "
             f"did not fit in {a.get('max_states'):,} states ({len(_todo(results))} runs, {len(saved)} tried here): {fit} fit "
             f"in {args.max_states:,}; {unflagged} seed-steps outside 3 se + 0.01 that no flag marks; {machine()}")
    from sweep import _suffix

    report(__file__, title, table(rows, ["episode", "perspective", "exact states", "exact s", "seeds", "seed-steps",
                                         "outside, unflagged", "outside, flagged", "largest gap, unflagged",
                                         "largest gap"]),
           suffix=_suffix(args.per_cell, a.get("rationality", 1.0), args.start, bool(a.get("engine"))))


if __name__ == "__main__":
    main()
