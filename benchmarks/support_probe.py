"""Where a confidently wrong SIS answer comes from: the states its populations hold against the
exact posterior, per hypothesis and step.

    python benchmarks/support_probe.py [--cases EPISODE:PERSPECTIVE:RATIONALITY:SEED:PARTICLES:STEPS ...]
        [--start 400000 100000] [--per-cell 1] [--max-states 5000000] [--engine KEY=VALUE ...] [--suffix _NAME]

For each case, :class:`~ppl_publicself.inference.SIS` at its defaults (``PARTICLES`` 0) or one pass
of ``PARTICLES`` particles (no growth, the default exact prefix), and exact enumeration, run on
the episode's prefix up to the last step asked (the filter is causal: the same answers as on the
whole episode; with the adaptive effort, the populations read at a step are those of the pass
that gives its answer). At every step asked, for each hypothesis (apple, pear) it prints:

* **held**: the exact posterior's mass, under that hypothesis, on the states that the hypothesis's
  SIS populations hold (all replicates together). Below 1, the populations have lost part of the
  support; near 0, the states that explain the actions so far are gone (no spread between
  replicates can show it: none of them holds them);
* **heaviest stratum**: the kind of explanation (which fruits the belief holds, as bits of fruits 0
  to 3) that exact weighs most, its exact mass, SIS's mass on it, and the share of its exact mass
  on held states: a stratum of many states (e.g. three fruits known, each at one of 56 cells)
  whose mass SIS misjudges while it holds a small part of it is a support loss in "where";
* **held states, exact weights**: P(apple) from exact's weights on the states held (an oracle
  answer: what SIS would say if every state it holds were weighed by all its histories, the notice
  times that lead to it, instead of the sampled ones);
* **recomputed**: the same weights computed from the held states alone, without exact
  enumeration. In this model a belief only grows (a fruit goes from unknown to its cell), so every
  history of a state passes through its sub-states (some of its known fruits unknown), and a
  forward pass over the union of the held states' sub-states from step 0 gives each held state's
  exact weight (:func:`substate_weights`). The columns give that union's size, the pass's time and
  the largest difference of its log-weights from exact's: the building block of a sampler that
  weighs the states it holds exactly (not built; see the findings);
* **top**: the state exact weighs most, its exact share, and its share in SIS's pooled
  populations of that hypothesis (0 if not held). A held state whose SIS share is far below its
  exact one is underweighted: SIS's weight of a state sums the histories (notice times) that
  survived the resampling, exact's sums all of them.

The episodes follow the sweep's seed rule (:func:`~ppl_publicself.paper.episodes.sweep_episodes`,
one per type and policy from ``--start``). The default cases are the fresh episode whose sampled seeds
contradict an exact larger pass (``benchmarks/results/sweep_start400000_rationality2.md``) and the
benchmark sweep's one seed outside the band around exact with a small error at a step every other
seed flags, and one seed of its run whose seeds share a bias (both in ``benchmarks/results/sweep_exact.md``). The
engine's particles are read through its per-step summary (a private hook of
``ppl_publicself.inference._forward``, patched for this probe only).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import engine_settings, machine, report, table  # noqa: E402

DEFAULT_CASES = ("sweep_blind_pi_a_400003:btom:2:1:0:12,13,14,15,16", "sweep_simple_pi_p_100067:publicself:1:9:0:11,12,13",
                 "sweep_blind_pi_a_100019:btom:1:0:0:18,19,20")


def _case(text: str):
    parts = text.split(":")
    if len(parts) != 6:
        sys.exit(f"--cases: {text!r} is not EPISODE:PERSPECTIVE:RATIONALITY:SEED:PARTICLES:STEPS "
                 "(e.g. sweep_blind_pi_a_400003:btom:2:1:8000:12,13,14)")
    name, persp, beta, seed, n, steps = parts
    try:
        return name, persp, float(beta), int(seed), int(n), sorted({int(s) for s in steps.split(",")})
    except ValueError:
        sys.exit(f"--cases: {text!r}: RATIONALITY is a number, SEED and PARTICLES whole numbers, STEPS "
                 "comma-separated step indices")


def _strata(cell, bucket):
    """Which fruits each state's belief holds, one bit per fruit (as the model's ``strata``)."""
    import torch

    return ((cell != bucket).long() * (2 ** torch.arange(cell.shape[1]))).sum(1)


def _keys(cell, radix: int):
    """One int64 key per row of cells (radix ``radix``)."""
    import torch

    key = torch.zeros(cell.shape[0], dtype=torch.long)
    for j in range(cell.shape[1]):
        key = key * radix + cell[:, j]
    return key


def _canon(cell, groups):
    """The cells with every exchangeable group sorted (the engines' lumped form)."""
    import torch

    cell = cell.clone()
    for g in groups:
        cell[:, list(g)] = torch.sort(cell[:, list(g)], -1).values
    return cell


def substate_weights(model, targets, t_end: int):
    """``(log_w (S, K), sub-states)``: the exact log joint weight of each target state (S, F) at the
    end of step ``t_end`` under every hypothesis, from a forward pass over the union of the targets'
    sub-states only (the states with some of a target's known fruits unknown, in the lumped form of
    each step). Exact because the fruit field's beliefs only grow: a state's histories never leave
    its sub-states."""
    import itertools
    import math

    import torch

    from ppl_publicself.inference._expand import _flatten, _site_logs, _trace
    from ppl_publicself.inference._forward import _groups
    from ppl_publicself.inference._particles import _Particles

    S, F = targets.shape
    radix, B = model.state_radix, model.bucket
    subs = torch.unique(torch.cat([torch.where(torch.tensor(m, dtype=torch.bool)[None], targets,
                                               torch.full_like(targets, B))
                                   for m in itertools.product((False, True), repeat=F)]), dim=0)
    state: dict = {}
    tr = _trace(lambda: model.init(state, 1), -2)
    site = tr.nodes[model.hypothesis_site]
    prior = site["fn"].log_prob(site["value"]).reshape(-1).double()
    state, inc, _ = _flatten(model, state, _site_logs(tr, skip=model.hypothesis_site), 1)
    pts = _Particles(model, state, (prior[None, :] + inc).clone(), torch.zeros(1, dtype=torch.long))
    prev, keys = None, None

    def within(p, groups):
        ok = torch.isin(_keys(_canon(p.state["cell"], groups), radix), keys)
        return p if bool(ok.all()) else p.take(torch.nonzero(ok).flatten())

    for t in range(t_end + 1):
        groups = _groups(model, t)
        if groups != prev:
            keys = torch.unique(_keys(_canon(subs, groups), radix))
            if prev is not None:
                pts = within(pts.unlump(prev, groups), groups)
        for sub in model.substeps(t):
            pts = pts.apply(sub)
            if sub.branching > 1:
                pts = within(pts, groups).merge()
        if groups:
            pts = pts.sort_groups(groups)
        prev = groups
    k = _keys(pts.state["cell"], radix)
    order = torch.argsort(k)
    kt = _keys(_canon(targets, prev), radix)
    pos = torch.searchsorted(k[order], kt).clamp(max=len(k) - 1)
    hit = k[order][pos] == kt
    out = torch.full((S, pts.W.shape[1]), -math.inf, dtype=torch.float64)
    out[hit] = pts.W[order[pos[hit]]]
    return out, len(pts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=list(DEFAULT_CASES))
    ap.add_argument("--start", type=int, nargs="+", default=[400000, 100000],
                    help="the sweep rule's first scenario seeds (the benchmark sweep's, 100000, with 5 episodes "
                         "per type and policy; any other with --per-cell)")
    ap.add_argument("--per-cell", type=int, default=1, help="episodes per type and policy from a --start "
                    "other than the benchmark sweep's")
    ap.add_argument("--max-states", type=int, default=5_000_000)
    ap.add_argument("--engine", nargs="*", default=[], help="SIS settings, KEY=VALUE (Python literals, e.g. adapt=0.5)")
    ap.add_argument("--suffix", default="", help="write the table to support_probe<SUFFIX>.md (e.g. _700011), "
                    "never over the default cases' record")
    args = ap.parse_args()
    engine_kw = engine_settings(args.engine)
    cases = [_case(c) for c in args.cases]

    import torch

    from ppl_publicself import inference, models
    from ppl_publicself.inference import _forward
    from ppl_publicself.paper.episodes import SWEEP_START, sweep_episodes

    torch.set_num_threads(1)
    by_name = {e.meta["name"]: e for start in args.start
               for e in sweep_episodes(5 if start == SWEEP_START else args.per_cell, start=start)}
    seen: dict = {}
    tag = [None]
    summarise = _forward._summarise

    def capture(model, pts, t, rec, *a, **k):
        lz = summarise(model, pts, t, rec, *a, **k)
        seen[(tag[0], t)] = (pts.state["cell"], pts.W, pts.island)
        seen["bucket"], seen["model"] = model.bucket, model  # the cell value of a fruit not held
        return lz

    def run_pass(eng, model, progress, n, *a, **k):  # which effort level is running
        tag[0] = ("sis", n)
        return run_pass.orig(eng, model, progress, n, *a, **k)

    run_pass.orig = inference.SIS._pass
    _forward._summarise = capture
    inference.SIS._pass = staticmethod(run_pass)
    rows, t_all = [], time.perf_counter()
    for name, persp, beta, seed, n, steps in cases:
        if name not in by_name:
            sys.exit(f"--cases: no episode {name!r} from --start {args.start} ({', '.join(sorted(by_name)[:4])}, ...)")
        ep = by_name[name].prefix(max(steps) + 1)
        spec = models.make(persp, belief="probabilistic", rationality=beta)
        seen.clear()
        tag[0] = "exact"
        ex = inference.infer(ep, spec, inference.Enumeration(draws=0, max_states=args.max_states))
        eng = inference.SIS(seed=seed, draws=0, **engine_kw) if n == 0 else \
            inference.SIS(seed=seed, particles=n, draws=0, target_error=None, **engine_kw)
        post = inference.infer(ep, spec, eng)
        R, B = eng.replicates, seen["bucket"]
        for t in steps:
            cx, wx, _ = seen[("exact", t)]
            cs, ws, isl = seen[(("sis", int(post.particles[t])), t)]
            split = int(isl.max()) > 0
            kx, ks = _strata(cx, B), _strata(cs, B)
            # each hypothesis's held states, and which of exact's states they are (once per step)
            lut = {r: i for i, r in enumerate(map(tuple, cx.tolist()))}
            mines, helds, masks = [], [], []
            for h in (0, 1):
                mine = (isl // R == h) if split else torch.ones(len(isl), dtype=torch.bool)
                held = {tuple(r) for r in cs[mine].tolist()}
                mask = torch.zeros(len(cx), dtype=torch.bool)
                mask[[lut[r] for r in held if r in lut]] = True
                mines.append(mine), helds.append(held), masks.append(mask)
            # exact's weights on the states each hypothesis's populations hold (an oracle: what SIS
            # would answer with every held state weighed by all its histories, not the sampled ones)
            held_w = [torch.logsumexp(wx[m, h], 0) if bool(m.any()) else torch.tensor(-float("inf"))
                      for h, m in enumerate(masks)]
            oracle = float(torch.softmax(torch.stack(held_w), 0)[0])
            # the same from the held states alone
            t1 = time.perf_counter()
            uniq = torch.unique(cs, dim=0)
            lw, n_sub = substate_weights(seen["model"], uniq, t)
            dt = time.perf_counter() - t1
            at = torch.tensor([lut[r] for r in map(tuple, uniq.tolist())])
            both = torch.isfinite(lw) & torch.isfinite(wx[at])
            diff = float((lw - wx[at])[both].abs().max())
            for h, label in ((0, "apple"), (1, "pear")):
                px = torch.softmax(wx[:, h], 0)
                mine, held, mask = mines[h], helds[h], masks[h]
                j = int(torch.argmax(px))
                top = tuple(cx[j].tolist())
                wsh = ws[mine, h]
                ps = torch.softmax(wsh, 0)
                hit = [i for i, r in enumerate(cs[mine].tolist()) if tuple(r) == top]
                share = float(ps[hit].sum()) if hit else 0.0
                kmass = torch.zeros(int(kx.max()) + 1, dtype=px.dtype).index_add(0, kx, px)
                k = int(torch.argmax(kmass))
                in_k = kx == k
                sis_k = float(ps[ks[mine] == k].sum())
                rows.append([name, persp, f"{beta:g}", str(seed), f"{int(post.particles[t]):,}", str(t),
                             f"{float(post.p_apple[t]):.3f} +/- {float(post.mc_se[t]):.3f}",
                             f"{float(ex.p_apple[t]):.3f}", f"{oracle:.3f}", f"{n_sub:,}", f"{dt:.1f}", f"{diff:.0e}",
                             label, f"{len(held):,} of {int(ex.n_states[t]):,}", f"{float(px[mask].sum()):.4f}",
                             f"{k:04b}"[::-1] + f" ({int(in_k.sum()):,} states)", f"{float(kmass[k]):.3f}", f"{sis_k:.3f}",
                             f"{float(px[in_k & mask].sum() / kmass[k]):.3f}",
                             str(top), f"{float(px[j]):.3f}", f"{share:.3f}"])
                print(*rows[-1], flush=True)
    _forward._summarise, inference.SIS._pass = summarise, staticmethod(run_pass.orig)
    starts = ", ".join(map(str, args.start))
    report(__file__, f"SIS's populations against exact enumeration, per hypothesis (SIS at its defaults where "
                     f"particles is shown as grown, else one pass; probabilistic beliefs; episodes of the sweep "
                     f"rule from {starts}); {machine()}; {time.perf_counter() - t_all:.0f} s",
           table(rows, ["episode", "perspective", "rationality", "seed", "particles", "step", "SIS P(apple)",
                        "exact", "held states, exact weights", "recomputed: sub-states", "s", "max |log w - exact|",
                        "hypothesis", "states held (of exact's)", "exact mass held",
                        "heaviest stratum (fruits 0-3 known)", "its exact mass", "its SIS mass", "its mass held",
                        "exact's top state (cells)", "its exact share", "its SIS share"]),
           suffix=args.suffix)


if __name__ == "__main__":
    main()
