"""Exact inference for the food-truck models: the forward-backward algorithm on their tables.

For a conditioned :class:`~ppl_publicself.models.foodtrucks.FoodTruckModel` this computes, for
every step ``t`` of the path, the posterior over desires given the path so far (filtering: it
uses nothing after ``t``) and the posterior over the student's initial belief given the path so
far (smoothing back to ``t = 0``); the original reports both at the last step. Everything is exact
(the desire grid and the reachable beliefs are enumerated), in log space.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..models.foodtrucks import FoodTruckModel, FoodTruckSpec
from ..world.foodtrucks.campus import FAR_OPTIONS, TRUCKS

__all__ = ["FoodTruckPosterior", "infer_scenario", "sweep"]


@dataclass
class FoodTruckPosterior:
    """What a model infers along one scenario's path, one row per step ``t`` (the student at
    ``path[t]``): ``desire[t]`` the expected desire rating (1 to 7) of K, L, M given steps
    ``0..t``; ``belief[t]`` the expected initial belief over the far spot (L, M, nothing) given
    steps ``0..t``; ``p_desire[t]`` the full posterior over the utility grid; ``log_evidence[t]``
    the log probability of the path up to ``t``."""

    model: str
    beta: float
    scenario: int
    desire: np.ndarray
    belief: np.ndarray
    p_desire: np.ndarray
    log_evidence: np.ndarray

    @property
    def final(self) -> dict[str, np.ndarray]:
        """The last step's desire and belief (what the original compares with people)."""
        return {"desire": self.desire[-1], "belief": self.belief[-1]}

    def to_rows(self) -> list[dict]:
        rows = []
        for t in range(len(self.desire)):
            for k, name in enumerate(TRUCKS):
                rows.append({"t": t, "quantity": "desire", "option": name, "value": float(self.desire[t, k])})
            for k, name in enumerate(FAR_OPTIONS):
                rows.append({"t": t, "quantity": "belief", "option": name, "value": float(self.belief[t, k])})
        return rows


def _forward_backward(m: FoodTruckModel, beta: float):
    """Scaled forward pass in probability space carrying the joint of (desire, initial belief,
    current belief), so that every step's filtered desire and smoothed initial belief come out
    of one pass (batched matrix products, one per desire)."""
    tab = m.tables(beta)
    ranks = m.solution.ranks.astype(float)  # (G, 3)
    B0 = m.beliefs[0]
    G, Z0 = len(tab["prior_desire"]), len(B0)
    a0 = tab["prior_desire"][:, None] * tab["init"][None, :]  # (G, Z0)
    joint = np.zeros((G, Z0, Z0))
    joint[:, np.arange(Z0), np.arange(Z0)] = a0
    n = len(tab["M"]) + 1
    desire, belief, pdes, ev = np.empty((n, 3)), np.empty((n, B0.shape[1])), np.empty((n, G)), np.empty(n)
    log_c = 0.0
    for t in range(n):
        if t > 0:
            joint = joint @ tab["M"][t - 1]  # (G, Z0, Z_t) @ (G, Z_t, Z_t+1)
        total = joint.sum()
        if not total > 0:
            raise InputError("scenario.path", m.scenario.number, f"has probability 0 under {m.spec.model} at step {t}")
        joint = joint / total
        log_c += np.log(total)
        ev[t] = log_c
        pg = joint.sum((1, 2))
        pdes[t] = pg
        desire[t] = pg @ ranks
        belief[t] = joint.sum((0, 2)) @ B0
    return desire, belief, pdes, ev, joint.sum((0, 1))


def infer_scenario(spec: FoodTruckSpec, scenario, *, beta: float | None = None, model: FoodTruckModel | None = None,
                   world: int | None = None) -> FoodTruckPosterior:
    """Exact step-by-step posterior of ``spec`` on ``scenario`` (a conditioned ``model`` may be
    passed to reuse its tables across rationalities ``beta``)."""
    beta = spec.beta if beta is None else beta
    if spec.model == "publicself":
        return _publicself(spec, scenario, beta)
    m = model if model is not None else spec.condition(scenario, world)
    d, b, pd, ev, _ = _forward_backward(m, beta)
    return FoodTruckPosterior(spec.model, float(beta), scenario.number, d, b, pd, ev)


def final_belief(m: FoodTruckModel, beta: float) -> np.ndarray:
    """The student's expected belief over the far spot at each step (BToM's posterior mean,
    filtering: step ``t`` uses the path up to ``t``)."""
    tab = m.tables(beta)
    a = tab["prior_desire"][:, None] * tab["init"][None, :]
    out = [(a.sum(0) / a.sum()) @ m.beliefs[0]]
    for t, M in enumerate(tab["M"]):
        a = np.einsum("gz,gzy->gy", a, M)
        a = a / a.sum()
        out.append(a.sum(0) @ m.beliefs[t + 1])
    return np.array(out)


def _publicself(spec: FoodTruckSpec, scenario, beta: float) -> FoodTruckPosterior:
    """The student's estimate of BToM's inference: BToM under each world it cannot rule out,
    mixed, at each step, by the student's own belief (BToM's posterior mean of it)."""
    btom = spec.replace(model="btom")
    mine = final_belief(btom.condition(scenario), beta)  # (n, W)
    parts = {}
    for w in range(scenario.campus.n_worlds):
        if np.any(mine[:, w] > 0):
            try:
                parts[w] = infer_scenario(btom, scenario, beta=beta, world=w)
            except InputError:
                mine[:, w] = 0.0  # a path impossible in world w: the student cannot think it is there
    mix = mine / mine.sum(1, keepdims=True)
    n = len(mine)
    des = np.zeros((n, 3))
    bel = np.zeros((n, mine.shape[1]))
    pd = 0.0
    for w, p in parts.items():
        des += mix[:, w, None] * p.desire
        bel += mix[:, w, None] * p.belief
        pd = pd + mix[:, w, None] * p.p_desire
    ev = parts[scenario.world].log_evidence if scenario.world in parts else np.full(n, np.nan)
    return FoodTruckPosterior("publicself", float(beta), scenario.number, des, bel, np.asarray(pd), ev)


def final(m: FoodTruckModel, beta: float) -> dict[str, np.ndarray]:
    """The last step's desire, initial belief and the student's own final belief (its mean), by
    one forward and one backward pass (what a sweep over ``beta`` needs, without the per-step
    rows of :func:`infer_scenario`)."""
    tab = m.tables(beta)
    a = tab["prior_desire"][:, None] * tab["init"][None, :]
    alphas = [a / a.sum()]
    for M in tab["M"]:
        a = np.einsum("gz,gzy->gy", alphas[-1], M)
        s = a.sum()
        if not s > 0:
            raise InputError("scenario.path", m.scenario.number, f"has probability 0 under {m.spec.model}")
        alphas.append(a / s)
    b = np.ones_like(alphas[-1])
    for M in reversed(tab["M"]):
        b = np.einsum("gzy,gy->gz", M, b)
        b = b / b.max()
    p0 = (alphas[0] * b).sum(0)
    aT = alphas[-1]
    return {"desire": aT.sum(1) @ m.solution.ranks.astype(float), "belief": (p0 / p0.sum()) @ m.beliefs[0],
            "own_belief": aT.sum(0) @ m.beliefs[-1]}


def sweep(spec: FoodTruckSpec, scenarios, betas, *, progress: bool = True) -> dict:
    """Final desire and belief of ``spec`` for every scenario and rationality: arrays
    ``desire``, ``belief`` of shape ``(len(betas), len(scenarios), 3)`` (tables built once per
    scenario and world, and reused across ``betas``)."""
    from tqdm.auto import tqdm

    betas = [float(b) for b in betas]
    des = np.empty((len(betas), len(scenarios), 3))
    bel = np.empty_like(des)
    btom = spec.replace(model="btom") if spec.model == "publicself" else spec
    for j, sc in enumerate(tqdm(scenarios, desc=f"{spec.model} scenarios", disable=not progress)):
        m = btom.condition(sc)
        others = {}
        if spec.model == "publicself":
            for w in range(sc.campus.n_worlds):
                if w != sc.world:
                    try:
                        others[w] = btom.condition(sc, w)
                    except InputError:
                        pass  # the path cannot happen in world w
        for i, b in enumerate(betas):
            f = final(m, b)
            if spec.model != "publicself":
                des[i, j], bel[i, j] = f["desire"], f["belief"]
                continue
            mine = np.where([w == sc.world or w in others for w in range(sc.campus.n_worlds)], f["own_belief"], 0.0)
            mine = mine / mine.sum()
            d, bb = mine[sc.world] * f["desire"], mine[sc.world] * f["belief"]
            for w, mw in others.items():
                if mine[w] > 0:
                    g = final(mw, b)
                    d, bb = d + mine[w] * g["desire"], bb + mine[w] * g["belief"]
            des[i, j], bel[i, j] = d, bb
    return {"desire": des, "belief": bel, "betas": np.array(betas)}
