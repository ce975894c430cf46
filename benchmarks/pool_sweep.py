"""Pooling independent runs (``inference.pool``) against single runs, on the saved runs of a sweep:
flags, steps outside exact enumeration's band, and disagreements the single runs leave unflagged.

    python benchmarks/pool_sweep.py --sweep sweep.json=sweep_exact.json sweep_r4.json ... [--runs 3]

It reads what ``benchmarks/sweep.py --save`` wrote (every SIS seed's answers, errors and flags, and
exact enumeration where it fit) and, after ``=``, the larger exact answers that
``benchmarks/sweep_exact.py`` kept for that sweep's episodes. Each (episode, perspective)'s seeds are cut into groups of ``--runs``
consecutive seeds (0-2, 3-5, ... ; seeds left over are not used), and every group is pooled by the
package's own rule (:func:`ppl_publicself.inference.pooling.pool_answers`). For single runs
(every seed that a group uses) and for the pooled groups it prints: the share of (run, step)
cells flagged; against exact, the steps outside ``3 se + 0.01`` and those of them no flag marks;
and, among the single runs of a group, the steps where two of them disagree beyond their errors
and neither flags it (what pooling flags by construction: an identity, shown for scale).
Nothing is run again, so the times are the sweep's.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _common import report, table  # noqa: E402


def _key(r: dict) -> tuple:
    return int(r["i"]), str(r["persp"]), float(r.get("beta", 1.0))


def groups(results: list[dict], runs: int) -> dict:
    """(episode, perspective, rationality) -> list of seed groups, each a list of SIS runs."""
    by: dict = {}
    for r in results:
        if r["kind"] == "sis":
            by.setdefault(_key(r), []).append(r)
    out = {}
    for k, rs in by.items():
        rs = sorted(rs, key=lambda r: int(r["seed"]))
        out[k] = [rs[i:i + runs] for i in range(0, len(rs) - runs + 1, runs)]
    return out


def exact_answers(results: list[dict], extra: dict) -> dict:
    """(episode, perspective, rationality) -> exact P(apple) per step, where known."""
    out = {_key(r): np.asarray(r["p"], float) for r in results if r["kind"] == "exact" and r.get("p") is not None}
    for k, v in extra.items():
        i, persp, beta = k.split(",")
        if v.get("p") is not None:
            out[(int(i), persp, float(beta))] = np.asarray(v["p"], float)
    return out


def compare(results: list[dict], extra: dict, runs: int, label: str = "") -> list[list[str]]:
    from ppl_publicself.inference.pooling import pool_answers

    exact = exact_answers(results, extra)
    tally = {name: dict(cells=0, flagged=0, ex_steps=0, outside=0, outside_unflagged=0, apart_unflagged=0)
             for name in ("single", "pooled")}
    n_groups = 0
    for k, gs in groups(results, runs).items():
        for g in gs:
            n_groups += 1
            P = np.array([r["p"] for r in g], float)
            E = np.array([r["se"] for r in g], float)
            U = np.array([r["unresolved"] for r in g], bool)
            m, se, flag, apart = pool_answers(P, E, U)
            s, p = tally["single"], tally["pooled"]
            s["cells"] += U.size
            s["flagged"] += int(U.sum())
            p["cells"] += len(flag)
            p["flagged"] += int(flag.sum())
            s["apart_unflagged"] += int((apart & ~U.any(0)).sum())
            if k in exact:
                ex = exact[k][: P.shape[1]]
                T = len(ex)
                out_s = np.abs(P[:, :T] - ex) > 3 * E[:, :T] + 0.01
                out_p = np.abs(m[:T] - ex) > 3 * se[:T] + 0.01
                s["ex_steps"] += out_s.size
                s["outside"] += int(out_s.sum())
                s["outside_unflagged"] += int((out_s & ~U[:, :T]).sum())
                p["ex_steps"] += T
                p["outside"] += int(out_p.sum())
                p["outside_unflagged"] += int((out_p & ~flag[:T]).sum())
    rows = []
    for name, t in tally.items():
        rows.append([label, name if name == "single" else f"pooled, {runs} runs", str(n_groups * (runs if name == "single" else 1)),
                     f"{t['cells']:,}", f"{t['flagged'] / max(t['cells'], 1):.1%}", f"{t['ex_steps']:,}",
                     str(t["outside"]), str(t["outside_unflagged"]),
                     str(t["apart_unflagged"]) if name == "single" else "0 (an identity)"])
    return rows


HEADER = ["sweep", "answers", "runs", "(run, step) cells", "flagged", "steps against exact", "outside 3 se + 0.01",
          "outside, unflagged", "two runs apart beyond their errors, unflagged"]


def _label(a: dict, exact: bool) -> str:
    """What a saved sweep holds, in a few words."""
    if a.get("per_cell", 5) == 0:
        eps = ", ".join(a["episodes"]) if a.get("episodes") else "the six shipped episodes"
    elif a.get("per_cell", 5) == 5 and not a.get("start"):
        eps = "the 30 episodes"
    else:
        eps = f"{a.get('per_cell')} per cell from {a.get('start') or 100000:,}"
    if a.get("every", 1) > 1:
        nth = {2: "second", 3: "third"}.get(a["every"], f"{a['every']}th")
        eps = f"every {nth} of " + eps.replace("the ", "")
    return (f"{eps}, rationality {a.get('rationality', 1.0):g}, seeds 0-{a.get('seeds', 10) - 1}"
            + (" (and larger exact runs)" if exact else ""))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sweep", nargs="+", required=True, metavar="SWEEP[=EXACT]",
                    help="JSON written by benchmarks/sweep.py --save, each optionally =JSON of larger exact answers "
                         "(benchmarks/sweep_exact.py --exact)")
    ap.add_argument("--runs", type=int, default=3, help="runs pooled per group (consecutive seeds)")
    ap.add_argument("--suffix", default="", help="tells this record apart (pool_sweep<suffix>.md)")
    args = ap.parse_args()
    if args.runs < 2:
        ap.error(f"--runs {args.runs}: pool at least 2 runs")
    rows, settings = [], set()
    for item in args.sweep:
        path, _, exact = item.partition("=")
        for f in (path, exact):
            if f and not Path(f).is_file():
                ap.error(f"--sweep {item}: no file {f}")
        saved = json.loads(Path(path).read_text())
        a = saved["args"]
        settings.add(repr(a.get("engine") or "default"))
        extra = json.loads(Path(exact).read_text()) if exact else {}
        rows += compare(saved["results"], extra, args.runs, _label(a, bool(exact)))
    title = (f"Saved sweep runs ({', '.join(sorted(settings))} settings; exact enumeration from each sweep, up to its "
             f"bound, and beyond it where given); groups of {args.runs} consecutive seeds pooled by "
             "inference.pooling.pool_answers")
    report(__file__, title, table(rows, HEADER), suffix=args.suffix)


if __name__ == "__main__":
    main()
