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


def _forward_joint(m: FoodTruckModel, beta: float):
    """Scaled forward pass in probability space carrying the joint of (desire, initial belief,
    current belief), so that every step's filtered desire, smoothed initial belief and the
    student's own current belief (its mean) come out of one pass (batched matrix products, one
    per desire)."""
    tab = m.tables(beta)
    ranks = m.solution.ranks.astype(float)  # (G, 3)
    B0 = m.beliefs[0]
    G, Z0 = len(tab["prior_desire"]), len(B0)
    a0 = tab["prior_desire"][:, None] * tab["init"][None, :]  # (G, Z0)
    joint = np.zeros((G, Z0, Z0))
    joint[:, np.arange(Z0), np.arange(Z0)] = a0
    n = len(tab["M"]) + 1
    desire, belief, pdes, ev = np.empty((n, 3)), np.empty((n, B0.shape[1])), np.empty((n, G)), np.empty(n)
    own = np.empty_like(belief)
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
        own[t] = joint.sum((0, 1)) @ m.beliefs[t]
    return {"desire": desire, "belief": belief, "p_desire": pdes, "log_evidence": ev, "own_belief": own}


def infer_scenario(spec: FoodTruckSpec, scenario, *, beta: float | None = None, model: FoodTruckModel | None = None,
                   world: int | None = None) -> FoodTruckPosterior:
    """Exact step-by-step posterior of ``spec`` on ``scenario`` (a conditioned ``model`` may be
    passed to reuse its tables across rationalities ``beta``)."""
    beta = spec.beta if beta is None else beta
    if spec.model == "publicself":
        return _publicself(spec, scenario, beta)
    m = model if model is not None else spec.condition(scenario, world)
    r = _forward_joint(m, beta)
    return FoodTruckPosterior(spec.model, float(beta), scenario.number, r["desire"], r["belief"], r["p_desire"],
                              r["log_evidence"])


def _worlds(btom: FoodTruckSpec, scenario) -> dict[int, FoodTruckModel]:
    """BToM conditioned on ``scenario`` in every world its path can happen in (the true one first)."""
    out = {scenario.world: btom.condition(scenario)}
    for w in range(scenario.campus.n_worlds):
        if w != scenario.world:
            try:
                out[w] = btom.condition(scenario, w)
            except InputError:
                pass  # the path cannot happen in world w: the student cannot think it is there
    return out


def _mix(own: np.ndarray, parts: dict[int, dict], keys) -> dict[str, np.ndarray]:
    """PublicSelf's answer: the observer's inference in each world of ``parts``, weighted by the
    student's own belief ``own`` (``(..., W)``) renormalised over those worlds."""
    weight = np.zeros_like(own)
    for w in parts:
        weight[..., w] = own[..., w]
    weight = weight / weight.sum(-1, keepdims=True)
    return {k: sum(weight[..., w, None] * p[k] for w, p in parts.items()) for k in keys}


def _publicself(spec: FoodTruckSpec, scenario, beta: float) -> FoodTruckPosterior:
    """The student's estimate of BToM's inference: BToM under each world it cannot rule out,
    mixed, at each step, by the student's own belief (BToM's posterior mean of it)."""
    models = _worlds(spec.replace(model="btom"), scenario)
    true = _forward_joint(models[scenario.world], beta)
    own = true["own_belief"]
    parts = {w: (true if w == scenario.world else _forward_joint(m, beta))
             for w, m in models.items() if np.any(own[:, w] > 0)}
    mix = _mix(own, parts, ("desire", "belief", "p_desire"))
    return FoodTruckPosterior("publicself", float(beta), scenario.number, mix["desire"], mix["belief"],
                              mix["p_desire"], true["log_evidence"])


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
        models = _worlds(btom, sc) if spec.model == "publicself" else {sc.world: spec.condition(sc)}
        for i, b in enumerate(betas):
            f = final(models[sc.world], b)
            if spec.model == "publicself":
                parts = {w: (f if w == sc.world else final(m, b)) for w, m in models.items() if f["own_belief"][w] > 0}
                f = _mix(f["own_belief"], parts, ("desire", "belief"))
            des[i, j], bel[i, j] = f["desire"], f["belief"]
    return {"desire": des, "belief": bel, "betas": np.array(betas)}
