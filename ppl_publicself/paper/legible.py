"""Does acting to be understood make the actor understood? The legible actor against ``pi_a``/``pi_p``.

:func:`legibility_study` rolls out, in each of a seeded list of random scenarios, the shipped task
policy for the scenario's target (``pi_a`` for apples on even seeds, ``pi_p`` for pears on odd
ones) and the :class:`~ppl_publicself.policies.legible.LegibleActor` built on it, with the same
policy seed. The observer (BToM, exact enumeration) then judges each episode: its P(true intention)
after 25% and 50% of the episode's actions and at the end, and the episode's cost (actions to the
end, return).

With the observer's assumed cone equal to the true one, deterministic BToM equals deterministic
PublicSelf (an identity of the models), so the actor then optimises the judge's own number one
action ahead. The same episodes are therefore also judged by the probabilistic BToM (columns
``*_probabilistic``; exact enumeration up to 200,000 states, else SIS at its defaults, the
largest error in ``se_probabilistic``), which the actor did not optimise.

    python -m ppl_publicself.paper.legible [--scenarios 100] [--weight 4]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from .. import inference, models
from ..world import WorldConfig, random_scenario, rollout

__all__ = ["legibility_study", "summarise", "QUANTILES"]

#: the points of each episode the observer's judgment is read at (share of its actions)
QUANTILES = (0.25, 0.5, 1.0)


def _at(p: np.ndarray, q: float) -> float:
    """P after ``ceil(q * T)`` of the ``T`` actions (at least one)."""
    return float(p[max(0, math.ceil(q * len(p)) - 1)])


def _judge_probabilistic(ep, spec):
    try:
        return inference.infer(ep, spec, inference.Enumeration(draws=0, max_states=200_000))
    except inference.InferenceError:
        return inference.infer(ep, spec, inference.SIS(draws=0, seed=0))


def legibility_study(seeds=range(100), *, weight: float = 4.0, probabilistic: bool = True,
                     progress: bool = True) -> list[dict]:
    """One row per (scenario seed, actor): ``seed``, ``target``, ``actor`` (``base`` or
    ``legible``), ``policy``, ``length``, ``return``, ``touched_kind``, ``seen`` (steps the
    observer sees the actor), and ``p_true_25``, ``p_true_50``, ``p_true_100``: the deterministic
    observer's P(true intention) at those shares of the episode (see :data:`QUANTILES`); with
    ``probabilistic``, the same of the probabilistic observer (``p_true_25_probabilistic``, ...)
    and its largest error ``se_probabilistic`` (0 where exact)."""
    from tqdm.auto import tqdm

    from ..policies import load_actor
    from ..policies.legible import LegibleActor

    cfg = WorldConfig()
    judge = models.make("btom")
    judge_p = models.make("btom", belief="probabilistic")
    engine = inference.Enumeration(draws=0)
    rows = []
    for seed in tqdm(list(seeds), desc="legibility", unit="scenario", disable=not progress):
        target = "apple" if seed % 2 == 0 else "pear"
        base_name = "pi_a" if target == "apple" else "pi_p"
        sc = random_scenario(seed, cfg)
        for actor in ("base", "legible"):
            base = load_actor(base_name, target=target, config=cfg)
            pol = base if actor == "base" else LegibleActor(base, target, weight=weight, name=f"legible_{base_name}")
            ep = rollout(pol, sc, cfg, target=target, seed=seed)
            p = inference.infer(ep, judge, engine).p_apple
            p = p if target == "apple" else 1.0 - p
            row = {"seed": seed, "target": target, "actor": actor, "policy": pol.name, "length": len(ep),
                   "return": float(ep.outcome["return"]), "touched_kind": ep.outcome["touched_kind"],
                   "seen": int(ep.flags("observer_sees_actor")[1:].sum())}
            for q in QUANTILES:
                row[f"p_true_{round(100 * q)}"] = _at(p, q)
            if probabilistic:
                post = _judge_probabilistic(ep, judge_p)
                pp = post.p_apple if target == "apple" else 1.0 - post.p_apple
                for q in QUANTILES:
                    row[f"p_true_{round(100 * q)}_probabilistic"] = _at(pp, q)
                row["se_probabilistic"] = float(np.nan_to_num(post.mc_se, nan=0.0).max())
            rows.append(row)
    return rows


def _ci(x: np.ndarray, rng: np.random.Generator, n_boot: int = 2000) -> tuple[float, float, float]:
    """Mean and 95% percentile-bootstrap interval."""
    if len(x) == 0:
        return math.nan, math.nan, math.nan
    means = x[rng.integers(0, len(x), (n_boot, len(x)))].mean(1)
    return float(x.mean()), float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))


def summarise(rows: list[dict], seed: int = 0) -> list[dict]:
    """Per measure: the base's mean, the legible actor's, and the paired difference (legible -
    base), each with a 95% bootstrap interval over the scenarios (seeded); also over the scenarios
    where the observer saw the base or the legible actor at all."""
    by = {}
    for r in rows:
        by.setdefault(r["seed"], {})[r["actor"]] = r
    pairs = [v for v in by.values() if "base" in v and "legible" in v]
    out = []
    for subset, keep in (("all", lambda v: True), ("seen", lambda v: v["base"]["seen"] + v["legible"]["seen"] > 0)):
        ps = [v for v in pairs if keep(v)]
        judged = [f"p_true_{round(100 * q)}{sfx}" for sfx in ("", "_probabilistic") for q in QUANTILES]
        for m in [m for m in judged if ps and m in ps[0]["base"]] + ["length", "return"]:
            rng = np.random.default_rng(seed)
            b = np.array([v["base"][m] for v in ps], float)
            lg = np.array([v["legible"][m] for v in ps], float)
            out.append({"scenarios": subset, "n": len(ps), "measure": m, "base": _ci(b, rng), "legible": _ci(lg, rng),
                        "difference": _ci(lg - b, rng)})
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", type=int, default=100)
    ap.add_argument("--weight", type=float, default=4.0)
    args = ap.parse_args(argv)
    rows = legibility_study(range(args.scenarios), weight=args.weight)
    for s in summarise(rows):
        f = " ".join(f"{k} {v[0]:.3f} [{v[1]:.3f}, {v[2]:.3f}]" for k, v in s.items() if isinstance(v, tuple))
        print(s["scenarios"], s["n"], s["measure"], f)


if __name__ == "__main__":
    main()
