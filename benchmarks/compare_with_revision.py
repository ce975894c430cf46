"""Check that the model's defaults (and its new settings at their degenerate values) give the
answers of an earlier revision of the package, to 1e-9.

    python benchmarks/compare_with_revision.py [--rev a2115be] [--particles 300]

The earlier package is exported with ``git archive REV ppl_publicself`` into a temporary folder
and run in a subprocess with that folder first on ``PYTHONPATH``; the current tree then runs the
same cases with, in turn, the defaults, ``epsilon=0``, a one-point rationality grid at 1, a
situation prior of weight 0 and ``edge_actions=False, away_rule="side"`` given explicitly.
Cases: the six shipped episodes and the two constructed belief-feedback ones, for every
perspective and belief mode, the heuristic likelihood (exact enumeration for deterministic
beliefs, SIS with one seed for probabilistic ones: SIS is compared bit for bit, as its draws
must not change either). Prints the largest difference per field.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _common import export_package  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
FIELDS = ("p_intention", "p_known", "p_kind_side", "log_evidence", "se", "states")
VARIANTS = {"defaults": {}, "epsilon=0": {"epsilon": 0.0}, "grid=(1,)": {"rationality_grid": (1.0,)},
            "situation weight 0": {"situation_prior": "nearest_kind", "situation_weight": 0.0},
            "edges off, side": {"edge_actions": False, "away_rule": "side"}}


def run_cases(out: str, variant: str, particles: int) -> None:
    """Write every case's posterior fields under ``out`` (an .npz); ``variant`` names the new
    settings to pass (``"defaults"`` passes none, so an old package runs it too)."""
    import warnings

    warnings.filterwarnings("ignore")
    from ppl_publicself import inference, models
    from ppl_publicself.paper.constructed import excursion_right, sweep_past_target
    from ppl_publicself.paper.episodes import SHIPPED, shipped_episode

    import ppl_publicself

    root = Path(os.environ["PYTHONPATH"]).resolve()
    assert root in Path(ppl_publicself.__file__).resolve().parents, (ppl_publicself.__file__, root)
    kw = VARIANTS[variant]
    eps = {n: shipped_episode(n) for n in SHIPPED}
    eps["excursion_right"], eps["sweep_past_target"] = excursion_right(), sweep_past_target()
    res = {}
    for name, ep in eps.items():
        for persp in ("privateself", "btom", "publicself"):
            for belief in ("deterministic", "probabilistic"):
                spec = models.make(persp, belief=belief, likelihood="heuristic", **kw)
                eng = inference.Enumeration(draws=10) if belief == "deterministic" else \
                    inference.SIS(particles=particles, seed=1, draws=10)
                p = inference.infer(ep, spec, eng)
                for f in FIELDS:
                    res[f"{name}|{persp}|{belief}|{f}"] = np.asarray(getattr(p, f), float)
                res[f"{name}|{persp}|{belief}|draws"] = p.draws["intention"]
    np.savez(out, **res)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rev", default="a2115be", help="the earlier revision (default: before issue 11)")
    ap.add_argument("--particles", type=int, default=300)
    ap.add_argument("--_run", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args._run:
        run_cases(args._run[0], args._run[1], args.particles)
        return
    with tempfile.TemporaryDirectory() as tmp:
        old_root = export_package(args.rev, Path(tmp) / "old")
        runs = {"old": (old_root, "defaults")} | {v: (ROOT, v) for v in VARIANTS}
        out = {}
        for label, (root, variant) in runs.items():
            path = str(Path(tmp) / f"{label.replace(' ', '_').replace('=', '')}.npz")
            env = {**os.environ, "PYTHONPATH": str(root)}
            subprocess.run([sys.executable, __file__, "--particles", str(args.particles), "--_run", path, variant],
                           check=True, env=env, cwd=tmp)
            out[label] = dict(np.load(path))
    old = out.pop("old")
    ok = True
    for label, new in out.items():
        assert set(new) == set(old), f"{label}: other cases than the old run"
        worst = max(float(np.nanmax(np.abs(new[k].astype(float) - old[k].astype(float)))) if old[k].size else 0.0
                    for k in old)
        same = sum(bool(np.array_equal(new[k], old[k], equal_nan=True)) for k in old)
        print(f"{label:20s} vs {args.rev}: {len(old)} arrays, largest difference {worst:.3g}, bit-identical {same}")
        ok &= worst <= 1e-9
    print("OK: equal to 1e-9" if ok else "DIFFERENT")
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
