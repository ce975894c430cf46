"""The paper's open questions on its misleading episodes and at the observer's edges, as figures.

Section 5 says people departed from PublicSelf on the misleading episodes partly because they
"could have suspected the intentionality of the actor's behaviour" when it idled or turned back
and forth. :func:`misleading_figures` runs the observer (BToM) and PublicSelf on the two shipped
misleading episodes with and without the intentionality latents (an enumerated rationality grid,
a non-goal-directed component ``epsilon``) and reports how far P(intention) stays from 0 and 1,
over all seen steps and over the *hesitant* ones (the actor does nothing, or turns back the way
it just turned). :func:`excursion_figures` gives the attributed knowledge of the far fruit before
and after the constructed excursions under the two found-while-away rules.

    python -m ppl_publicself.paper.intentionality [--probabilistic]
"""

from __future__ import annotations

import argparse

import numpy as np

from .. import inference, models
from .constructed import back_out_and_return, long_excursion_facing
from .episodes import shipped_episode

__all__ = ["LATENTS", "hesitant_steps", "misleading_figures", "excursion_figures", "main"]

GRID = (0.5, 1.0, 2.0, 4.0)
#: the settings compared: the paper's model, then each latent alone and both
LATENTS = {"paper": {}, "rationality grid": {"rationality_grid": GRID},
           "epsilon 0.1": {"epsilon": 0.1}, "grid + epsilon 0.1": {"rationality_grid": GRID, "epsilon": 0.1}}
_NOOP, _CW, _CCW = 4, 2, 3


def hesitant_steps(episode) -> np.ndarray:
    """(T,) bool: the actor does nothing, or turns the other way from its last turn (however many
    steps before): where it idles or turns back and forth."""
    a = np.asarray(episode.actions)
    out = a == _NOOP
    last = -1
    for t, x in enumerate(a):
        if x in (_CW, _CCW):
            out[t] |= last in (_CW, _CCW) and x != last
            last = x
    return out


def misleading_figures(perspectives=("btom", "publicself"), belief: str = "deterministic",
                       likelihood="pi_meta", particles: int = 2000, seed: int = 0) -> list[dict]:
    """One row per (episode, perspective, setting of :data:`LATENTS`): over the steps whose
    action the subject sees, the mean margin ``min(P(apple), P(pear))`` (0: certain, 0.5: even),
    the same over the hesitant ones (:func:`hesitant_steps`), the largest ``|logit P(apple)|``,
    P(the actor's own target) at the end, the posterior mean rationality at the end and the least
    P(goal-directed) with the action it belongs to. Exact enumeration in the deterministic mode,
    SIS (``particles``, ``seed``) in the probabilistic one."""
    rows = []
    for name in ("misleading_pi_a", "misleading_pi_p"):
        ep = shipped_episode(name)
        hes = hesitant_steps(ep)
        for persp in perspectives:
            for label, kw in LATENTS.items():
                spec = models.make(persp, belief=belief, likelihood=likelihood, **kw)
                eng = inference.Enumeration(draws=0) if belief == "deterministic" else \
                    inference.SIS(particles=particles, seed=seed, draws=0, max_particles=particles)
                post = inference.infer(ep, spec, eng)
                seen = post.action_observed.astype(bool)
                p = np.clip(post.p_apple, 1e-300, 1 - 1e-16)
                margin = np.minimum(post.p_apple, post.p_pear)
                grid = kw.get("rationality_grid", (spec.settings.rationality,))
                goal = np.where(seen, post.p_goal_directed, np.inf)
                t_goal = int(np.argmin(goal))
                rows.append({
                    "episode": name, "perspective": persp, "setting": label,
                    "seen": int(seen.sum()), "hesitant": int((seen & hes).sum()),
                    "margin_seen": float(margin[seen].mean()),
                    "margin_hesitant": float(margin[seen & hes].mean()) if (seen & hes).any() else float("nan"),
                    "max_abs_logit": float(np.abs(np.log(p) - np.log1p(-p))[seen].max()),
                    "p_target_end": float(post.p_intention[-1, ("apple", "pear").index(ep.target)]),
                    "rationality_mean_end": float(np.dot(post.p_rationality[-1], grid)),
                    "min_goal_directed": float(goal[t_goal]) if np.isfinite(goal[t_goal]) else float("nan"),
                    "min_goal_action": ("forward", "backward", "turn_cw", "turn_ccw", "noop")[int(ep.actions[t_goal])],
                    "min_goal_step": t_goal})
    return rows


def excursion_figures(perspectives=("btom", "publicself"), particles: int = 2000, seeds=(0, 1, 2),
                      likelihood="heuristic", fruit: int = 2) -> list[dict]:
    """The attributed knowledge of the far pear (fruit ``fruit``) on the last step seen before the
    constructed excursions (:func:`~ppl_publicself.paper.constructed.back_out_and_return`,
    :func:`~ppl_publicself.paper.constructed.long_excursion_facing`) and on the first step seen
    after, under ``away_rule="side"`` and ``"looked"``; probabilistic mode, SIS with each seed."""
    rows = []
    for make in (back_out_and_return, long_excursion_facing):
        ep = make()
        ins = ep.flags("observer_sees_actor")
        t_out = int(np.flatnonzero(ins[:-1] & ~ins[1:])[0])
        t_back = int(np.flatnonzero(~ins[:-1] & ins[1:])[0]) + 1
        for persp in perspectives:
            for rule in ("side", "looked"):
                spec = models.make(persp, belief="probabilistic", likelihood=likelihood, away_rule=rule)
                before, after = [], []
                for s in seeds:
                    post = inference.infer(ep, spec, inference.SIS(particles=particles, seed=s, draws=0,
                                                                                max_particles=particles))
                    before.append(post.p_known[t_out, fruit])
                    after.append(post.p_known[t_back, fruit])
                d = np.array(after) - np.array(before)
                rows.append({"episode": make.__name__, "perspective": persp, "away_rule": rule,
                             "away_steps": t_back - t_out - 1, "before": float(np.mean(before)),
                             "after": float(np.mean(after)), "change": float(d.mean()),
                             "change_spread": float(d.max() - d.min())})
    return rows


def _print(rows: list[dict], digits: int = 3) -> None:
    keys = list(rows[0])
    fmt = lambda v: f"{v:.{digits}f}" if isinstance(v, float) else str(v)  # noqa: E731
    cells = [[fmt(r[k]) for k in keys] for r in rows]
    widths = [max(len(k), *(len(c[i]) for c in cells)) for i, k in enumerate(keys)]
    print(" | ".join(k.ljust(w) for k, w in zip(keys, widths)))
    for c in cells:
        print(" | ".join(v.ljust(w) for v, w in zip(c, widths)))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--probabilistic", action="store_true", help="also the probabilistic mode (SIS, slower)")
    ap.add_argument("--particles", type=int, default=2000)
    args = ap.parse_args(argv)
    print("Misleading episodes, deterministic beliefs, pi_meta, exact enumeration:")
    _print(misleading_figures())
    if args.probabilistic:
        print(f"\nMisleading episodes, probabilistic beliefs, pi_meta, SIS {args.particles} particles (seed 0):")
        _print(misleading_figures(belief="probabilistic", particles=args.particles))
    print(f"\nExcursions: P(the far pear is known) before leaving and on coming back (probabilistic, heuristic "
          f"likelihood, SIS {args.particles} particles, mean over seeds 0-2):")
    _print(excursion_figures(particles=args.particles))


if __name__ == "__main__":
    main()
