"""Whether moves with exact history weights bring back an explanation SIS's populations lost: per
step, SIS, the answer recomputed from exact weights on the states SIS holds, the same with
Metropolis moves of the held states, and exact enumeration.

    python benchmarks/move_probe.py [--cases EPISODE:PERSPECTIVE:RATIONALITY:SEED:PARTICLES:LAST ...]
        [--start 700000 400000] [--sweeps 4] [--before] [--proposal uniform|action] [--max-states 5000000]
        [--suffix _NAME]

For each case, :class:`~ppl_publicself.inference.SIS` (at its defaults where ``PARTICLES`` is 0, else one
pass of ``PARTICLES`` particles) runs on the episode's prefix up to step ``LAST`` three ways:

* **SIS**: as it is;
* **rescored**: at every step where the populations are split, each hypothesis's answer is also
  recomputed from the distinct states its populations hold, each weighed exactly by all its
  histories (:func:`support_probe.substate_weights`: a forward pass over their sub-states from
  step 0), ``P(h) = sum_held w_h / sum_h sum_held w_h``. It needs no exact enumeration, and it is
  a lower bound of each hypothesis's evidence: the mass of the states no population holds is
  missing from it;
* **moved**: the same, and after every step (``--before``: after the step's action weighs the
  states and before its answer) ``--sweeps`` Metropolis moves of every particle: one of its known
  fruits, chosen uniformly, proposed at a cell chosen uniformly among those the fruit may be in
  (``--proposal action``: weighted by the step's evidence, the subject's view and the action, with
  the rest of the belief as it is, an independence proposal), accepted by the ratio of the two
  states' exact weights under the particle's hypothesis (times the proposal's ratio). The
  kernel leaves the exact posterior invariant, and a weighted population stays properly weighted
  under it, so the particles keep their importance weights. Equal states are merged afterwards.

The moves draw from a random stream of their own, so a case's first pass splits as SIS's does.
Exact enumeration gives the reference. This is a probe of a direction, not an engine: each
rescoring and each move sweep is a pass over the held states' sub-states from step 0 (0.2 to 2 s).
The engine's internals are read and patched for the probe only (``_forward._summarise`` and
``_forward._Pass.end_step``), and restored after each run. The default cases are the fresh episodes
whose sampled seeds disagree with exact ones without a flag (``benchmarks/results/adapt_findings.md``,
``exact_reach_findings.md``).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, report, table  # noqa: E402

DEFAULT_CASES = ("sweep_simple_pi_p_700011:btom:4:0:0:9", "sweep_simple_pi_p_700011:btom:4:1:0:9")


def _case(text: str):
    parts = text.split(":")
    if len(parts) != 6:
        sys.exit(f"--cases: {text!r} is not EPISODE:PERSPECTIVE:RATIONALITY:SEED:PARTICLES:LAST "
                 "(e.g. sweep_simple_pi_p_700011:btom:4:0:0:9)")
    name, persp, beta, seed, n, last = parts
    try:
        return name, persp, float(beta), int(seed), int(n), int(last)
    except ValueError:
        sys.exit(f"--cases: {text!r}: RATIONALITY is a number, SEED, PARTICLES and LAST whole numbers")


def _held_answer(model, pts, t: int, replicates: int, substate_weights) -> float:
    """P(first intention) from exact weights on the distinct states each hypothesis's populations
    hold (island ``j`` holds hypothesis ``j // replicates``): one sub-state pass for them all."""
    import torch

    from ppl_publicself.inference._hypotheses import _hyp_group

    h = pts.island // replicates
    uniq, inv = torch.unique(pts.state["cell"], dim=0, return_inverse=True)
    lw, _ = substate_weights(model, uniq, t)  # (U, K): every held state under every hypothesis
    lz = []
    for k in range(pts.W.shape[1]):
        mine = torch.unique(inv[h == k])  # the distinct states hypothesis k's populations hold
        lz.append(torch.logsumexp(lw[mine, k], 0) if len(mine) else torch.tensor(-math.inf, dtype=torch.float64))
    p = torch.softmax(torch.stack(lz), 0)
    return float(p[_hyp_group(model) == 0].sum())


def _step_evidence(model, cells, t: int):
    """(N, K) log-weight of step ``t``'s pieces that do not branch (the subject's view, the action)
    for the states ``cells`` (N, F), under every hypothesis."""
    import torch

    from ppl_publicself.inference._expand import _flatten, _site_logs, _trace

    n = cells.shape[0]
    state: dict = {}
    _trace(lambda: model.init(state, n), -2)  # the enumerated hypothesis, as the engines hold it
    state["cell"] = cells
    lw = torch.zeros(n, model.n_hypotheses, dtype=torch.float64)
    for piece in model.substeps(t):
        if piece.branching > 1:
            continue
        st = dict(state)
        tr = _trace(lambda: piece.fn(st), -3)
        _, inc, _ = _flatten(model, st, _site_logs(tr, None, model.hypothesis_site), n)
        lw = lw + inc
    return lw


def _move(run, t: int, groups, sweeps: int, substate_weights, canon, stats, proposal: str = "uniform") -> None:
    """``sweeps`` Metropolis moves of every particle of ``run`` (see the module doc)."""
    import torch

    from ppl_publicself.inference._particles import _Particles

    model, pts = run.model, run.pts
    gen = getattr(run, "_move_gen", None)
    if gen is None:
        gen = run._move_gen = torch.Generator().manual_seed(7919 * (run.engine.seed + 1) + run.per_island)
    B, R = model.bucket, run.replicates
    possible = model._prior_w[:, :B] > 0  # (F, C): where each fruit may be
    t0 = time.perf_counter()
    for _ in range(sweeps):
        cell = pts.state["cell"]
        N = cell.shape[0]
        known = cell != B
        nk = known.sum(1)
        movable = nk > 0
        if not bool(movable.any()):
            break
        kth = (torch.rand(N, generator=gen) * nk.clamp(min=1)).floor().long()
        f = ((known.long().cumsum(1) == (kth + 1)[:, None]) & known).float().argmax(1)
        poss = possible.index_select(0, f)
        rows = torch.arange(N)
        h = pts.island // R
        log_q = torch.zeros(N, dtype=torch.float64)  # log q(old) - log q(new): 0 for the uniform proposal
        if proposal == "action":
            # an independence proposal per particle: the fruit's possible cells weighted by step t's
            # evidence with the rest of the particle's belief as it is
            cnt = poss.sum(1)
            owner = torch.repeat_interleave(rows, cnt)
            cand = torch.nonzero(poss)[:, 1]  # the possible cells, particle by particle
            alt = cell.index_select(0, owner).clone()
            alt[torch.arange(len(owner)), f.index_select(0, owner)] = cand
            ev = _step_evidence(model, alt, t).gather(1, h.index_select(0, owner)[:, None])[:, 0]
            ev = torch.where(torch.isfinite(ev), ev, torch.full_like(ev, -1e30))
            start = torch.cumsum(cnt, 0) - cnt
            mx = torch.full((N,), -math.inf, dtype=torch.float64).scatter_reduce(0, owner, ev, "amax")
            e = torch.exp(ev - mx.index_select(0, owner))
            z = torch.zeros(N, dtype=torch.float64).index_add(0, owner, e)
            lq = torch.log(e) - torch.log(z.index_select(0, owner))  # log q(cell | the rest), per segment
            # inverse CDF within each particle's segment: segment i spans (i, i + 1] of the running sum
            cum = torch.cumsum(torch.exp(lq), 0)
            u = torch.rand(N, generator=gen, dtype=torch.float64)
            pick = torch.searchsorted(cum, rows.double() + u)
            pick = torch.minimum(torch.maximum(pick, start), start + cnt - 1)
            newc = cand.index_select(0, pick)
            cur_c = cell[rows, f]
            ok = poss[rows, cur_c.clamp(max=poss.shape[1] - 1)] & (cur_c < poss.shape[1])
            old_pos = start + poss.long().cumsum(1).gather(1, cur_c.clamp(max=poss.shape[1] - 1)[:, None])[:, 0] - 1
            log_q = torch.where(ok, lq.index_select(0, old_pos.clamp(min=0, max=len(lq) - 1)) - lq.index_select(0, pick),
                                torch.full((N,), -math.inf, dtype=torch.float64))
        else:
            kk = (torch.rand(N, generator=gen) * poss.sum(1)).floor().long()
            newc = ((poss.long().cumsum(1) == (kk + 1)[:, None]) & poss).float().argmax(1)
        prop = cell.clone()
        prop[rows, f] = torch.where(movable, newc, cell[rows, f])
        prop = canon(prop, groups) if groups else prop
        uniq, inv = torch.unique(torch.cat([cell, prop]), dim=0, return_inverse=True)
        lw, _ = substate_weights(model, uniq, t)
        cur, new = lw[inv[:N], h], lw[inv[N:], h]
        acc = (torch.log(torch.rand(N, generator=gen, dtype=torch.float64)) < new - cur + log_q) & movable \
            & torch.isfinite(new)
        stats["proposed"] += int(movable.sum())
        stats["accepted"] += int(acc.sum())
        pts = _Particles(model, {**pts.state, "cell": torch.where(acc[:, None], prop, cell)}, pts.W, pts.island,
                         pts.anc, pts.frac)
        pts = pts.sort_groups(groups) if groups else pts.merge()
    run.pts = pts
    stats["s"] += time.perf_counter() - t0


def _run(ep, spec, eng, mode: str, sweeps: int, before: bool, substate_weights, canon, proposal="uniform"):
    """One SIS run, ``mode`` ``"rescored"`` or ``"moved"``: the posterior, the rescored answer per
    step (from the pass that gives the step's answer) and the moves' statistics."""
    from ppl_publicself import inference
    from ppl_publicself.inference import _forward

    summarise, end_step = _forward._summarise, _forward._Pass.end_step
    held: dict = {}
    stats = {"proposed": 0, "accepted": 0, "s": 0.0}

    def summ(model, pts, t, rec, *a, **k):
        lz = summarise(model, pts, t, rec, *a, **k)
        if int(pts.island.max()) > 0:  # a later (larger) pass overrides
            held[t] = _held_answer(model, pts, t, eng.replicates, substate_weights)
        else:
            held[t] = float(rec["p_intention"][-1][0])  # one exact population: the answer is exact
        return lz

    def step_end(self, t, groups):
        moving = mode == "moved" and self.split and self.replicates is not None
        if moving and before:
            _move(self, t, groups, sweeps, substate_weights, canon, stats, proposal)
        end_step(self, t, groups)
        if moving and not before and self.split:
            _move(self, t, groups, sweeps, substate_weights, canon, stats, proposal)

    _forward._summarise, _forward._Pass.end_step = summ, step_end
    try:
        post = inference.infer(ep, spec, eng)
    finally:
        _forward._summarise, _forward._Pass.end_step = summarise, end_step
    return post, held, stats


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=list(DEFAULT_CASES))
    ap.add_argument("--start", type=int, nargs="+", default=[700000, 400000],
                    help="the sweep rule's first scenario seeds (one episode per type and policy from each; five "
                         "from the benchmark sweep's own, 100000)")
    ap.add_argument("--sweeps", type=int, default=4, help="Metropolis sweeps of every particle per step")
    ap.add_argument("--before", action="store_true", help="move after the step's action weighs the states, before "
                    "its answer (default: after the answer and the resampling)")
    ap.add_argument("--proposal", choices=["uniform", "action"], default="uniform",
                    help="a moved fruit's new cell: uniform among its possible cells, or weighted by the step's "
                         "evidence (the subject's view and the action) with the rest of the belief as it is")
    ap.add_argument("--max-states", type=int, default=5_000_000)
    ap.add_argument("--suffix", default="", help="added to the record's name (move_probe<...><SUFFIX>.md), so that "
                    "other cases never overwrite the default cases' records")
    args = ap.parse_args()
    cases = [_case(c) for c in args.cases]

    import numpy as np
    import torch

    from ppl_publicself import inference, models
    from ppl_publicself.paper.episodes import SWEEP_START, sweep_episodes
    from support_probe import _canon, substate_weights

    torch.set_num_threads(1)
    # the benchmark sweep's own start has 5 episodes per type and policy, a fresh one 1
    by_name = {e.meta["name"]: e for start in args.start
               for e in sweep_episodes(5 if start == SWEEP_START else 1, start=start)}
    rows, t_all = [], time.perf_counter()
    for name, persp, beta, seed, n, last in cases:
        if name not in by_name:
            sys.exit(f"--cases: no episode {name!r} from --start {args.start} ({', '.join(sorted(by_name)[:4])}, ...)")
        ep = by_name[name].prefix(last + 1)
        spec = models.make(persp, belief="probabilistic", rationality=beta)
        ex = np.asarray(inference.infer(ep, spec, inference.Enumeration(draws=0, max_states=args.max_states)).p_apple)
        eng = inference.SIS(seed=seed, draws=0) if n == 0 else \
            inference.SIS(seed=seed, particles=n, draws=0, target_error=None)
        plain, held, _ = _run(ep, spec, eng, "rescored", 0, args.before, substate_weights, _canon)
        moved, mheld, st = _run(ep, spec, eng, "moved", args.sweeps, args.before, substate_weights, _canon,
                                args.proposal)
        acc = st["accepted"] / max(st["proposed"], 1)
        for t in range(len(ex)):
            rows.append([name, persp, f"{beta:g}", str(seed), str(t), f"{ex[t]:.4f}",
                         f"{plain.p_apple[t]:.4f} +/- {plain.mc_se[t]:.4f}", f"{held[t]:.4f}" if t in held else "",
                         f"{moved.p_apple[t]:.4f} +/- {moved.mc_se[t]:.4f}", f"{mheld[t]:.4f}" if t in mheld else "",
                         f"{acc:.2f}", f"{st['s']:.0f}"])
            print(*rows[-1], flush=True)
    when = "before each step's answer" if args.before else "after each step's answer and resampling"
    report(__file__, f"SIS, its answer from exact weights on the states it holds, and the same with {args.sweeps} "
                     f"Metropolis sweeps per step ({args.proposal} proposals) {when}, against exact enumeration (probabilistic beliefs; episodes "
                     f"of the sweep rule from {', '.join(map(str, args.start))}); {machine()}; "
                     f"{time.perf_counter() - t_all:.0f} s",
           table(rows, ["episode", "perspective", "rationality", "seed", "step", "exact", "SIS", "rescored",
                        "SIS, moved", "rescored, moved", "moves accepted", "moves s"]),
           suffix=("_before" if args.before else "") + ("" if args.proposal == "uniform" else f"_{args.proposal}")
           + args.suffix)


if __name__ == "__main__":
    main()
