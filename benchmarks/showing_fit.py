"""Fit sanity check of the doing model on Ho et al.'s (2016) demonstrations (not the full CV).

    python benchmarks/showing_fit.py [--data path/to/ho2016]

The doing actor (value iteration on the task's model rewards, Boltzmann at rationality beta,
conditioned on the demonstration's true rf) scores every demonstration-phase episode by the
negative log-likelihood of its actions, summed over the episode. Printed: the mean NLL per
demonstration of do- and show-condition demos (232 each) at the authors' softmax temperature
0.08 (beta 12.5; their code gives 21.11 and 43.00) and at the beta that maximises the
likelihood of all 464 demonstrations together. Then two checks against the README's other anchors:
the showing actor's mean NLL at the authors' settings (lambda 50, softmax temperature 1, the
observer's doing temperature 3, discount 0.9; planned exactly to ``--showing-horizon`` moves,
0 to skip; the authors' discretised solve gives 28.08 and 26.93), and the naive observer's
share of colours on the correct side of .5 and mean probability on the correct answer after
each demonstration (696 judgments per condition), at the observer temperatures 0.08 and 3.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ppl_publicself.worlds.showing import (ACTIONS, TEMP_008_BETA, DoingActor, ShowingActor, ShowingSettings, load,
                                           naive_beliefs, naive_posterior, rf_safe)

DEFAULT_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "ho2016"
#: the README's anchors (the authors' code, re-run): mean NLL per demo of the doing model at temp 0.08
ANCHORS = {"do": 21.11, "show": 43.00}
#: the showing model's (the authors' discretised belief MDP; hard-coded in their notebook)
SHOWING_ANCHORS = {"do": 28.08, "show": 26.93}
#: the naive observer's (accuracy, mean P(correct)) per condition, by observer temperature (README, re-run)
NAIVE_ANCHORS = {0.08: {"do": (0.7557, 0.7311), "show": (0.8362, 0.8256)},
                 3.0: {"do": (0.624, 0.612), "show": (0.803, 0.769)}}


def demo_nll(data, actor: DoingActor, beta: float) -> dict[str, np.ndarray]:
    """Per condition, the NLL of every demonstration under the doing actor at ``beta``."""
    lp = actor.log_policy(beta)
    grid = data.grid
    out: dict[str, list] = {"do": [], "show": []}
    for d in data.demonstrations:
        r = grid.rfs.index(d.rf)
        out[d.cond].append(-sum(lp[r, s, ACTIONS.index(a)] for s, a in zip(d.state_indices(grid), d.actions)))
    return {k: np.array(v) for k, v in out.items()}


def fit_beta(data, actor: DoingActor) -> float:
    """The beta maximising the likelihood of all demonstrations (bounded search on log beta)."""
    from scipy.optimize import minimize_scalar

    def total(log_beta):
        n = demo_nll(data, actor, float(np.exp(log_beta)))
        return float(n["do"].sum() + n["show"].sum())

    res = minimize_scalar(total, bounds=(np.log(1e-3), np.log(100.0)), method="bounded",
                          options={"xatol": 1e-6})
    return float(np.exp(res.x))


def showing_nll(data, horizon: int) -> dict[str, np.ndarray]:
    """Per condition, the NLL of every demonstration under the showing actor at the authors'
    settings, searched ``horizon`` moves deep."""
    g = data.grid
    actor = ShowingActor(g, ShowingSettings(horizon=horizon))
    out: dict[str, list] = {"do": [], "show": []}
    for d in data.demonstrations:
        s, a = d.state_indices(g), d.action_indices()
        beliefs = naive_beliefs(actor, s, a)
        out[d.cond].append(-sum(actor.log_policy(d.rf, si, b)[ai] for si, ai, b in zip(s, a, beliefs)))
    return {k: np.array(v) for k, v in out.items()}


def naive_accuracy(data, actor: DoingActor, beta: float) -> dict[str, tuple[float, float]]:
    """Per condition, the naive observer's share of colours on the correct side of .5 after each
    demonstration, and its mean probability on the correct answer."""
    out: dict[str, list] = {"do": [], "show": []}
    for d in data.demonstrations:
        p = naive_posterior(data.grid, d, beta, actor).p_safe[-1]
        truth = np.array(rf_safe(d.rf))
        out[d.cond].append(np.stack([np.where(truth, p > 0.5, p < 0.5), np.where(truth, p, 1 - p)]))
    return {k: tuple(np.concatenate(v, 1).mean(1)) for k, v in out.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(DEFAULT_DATA))
    ap.add_argument("--showing-horizon", type=int, default=6, help="search depth of the showing actor (0: skip)")
    args = ap.parse_args()
    data = load(args.data)
    actor = DoingActor(data.grid)
    best = fit_beta(data, actor)
    print(f"{'beta':>22} {'do-demos':>10} {'show-demos':>11}   (mean NLL per demonstration, 232 each)")
    for label, beta in (("12.5 (temp 0.08)", TEMP_008_BETA), (f"{best:.4f} (ML, all 464)", best)):
        n = demo_nll(data, actor, beta)
        print(f"{label:>22} {n['do'].mean():10.4f} {n['show'].mean():11.4f}")
    print(f"{'anchors (authors)':>22} {ANCHORS['do']:10.2f} {ANCHORS['show']:11.2f}   (at temp 0.08)")
    if args.showing_horizon > 0:
        n = showing_nll(data, args.showing_horizon)
        print(f"{'showing, H=' + str(args.showing_horizon):>22} {n['do'].mean():10.4f} {n['show'].mean():11.4f}"
              f"   (authors' settings; their solve: {SHOWING_ANCHORS['do']:.2f}, {SHOWING_ANCHORS['show']:.2f})")
    print("naive observer: accuracy / mean P(correct), do-demos | show-demos (696 colours each)")
    for temp, anchor in NAIVE_ANCHORS.items():
        acc = naive_accuracy(data, actor, 1.0 / temp)
        print(f"  temp {temp:<4}  ours {acc['do'][0]:.4f} / {acc['do'][1]:.4f} | {acc['show'][0]:.4f} / "
              f"{acc['show'][1]:.4f}   authors {anchor['do'][0]} / {anchor['do'][1]} | {anchor['show'][0]} / "
              f"{anchor['show'][1]}")


if __name__ == "__main__":
    main()
