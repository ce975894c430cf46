"""Exact inference for the food-truck models, on the shared engine.

A conditioned :class:`~ppl_publicself.worlds.foodtrucks.model.FoodTruckModel` is a
:class:`~ppl_publicself.inference.interface.SequentialModel`, so
:class:`~ppl_publicself.inference.Enumeration` runs it: for every step ``t`` of the path, the
posterior over desires given the path so far (it uses nothing after ``t``) and over the
student's initial belief given the path so far (the initial belief is carried in the state, so
this smoothing back to ``t = 0`` needs no backward pass); the original reports both at the last
step. Everything is exact (the desire grid and the reachable beliefs are enumerated).
"""

from __future__ import annotations

import numpy as np

from ...errors import InputError
from .model import FoodTruckModel, FoodTruckPosterior, FoodTruckSpec

__all__ = ["infer_scenario", "final", "sweep"]


def _run(m: FoodTruckModel, beta: float) -> FoodTruckPosterior:
    """Exact step-by-step posterior of a conditioned model at ``beta``: the shared
    :class:`~ppl_publicself.inference.Enumeration` engine on the model's program."""
    from ...inference import Enumeration

    return Enumeration(draws=0).run(m.at(beta))


def infer_scenario(spec: FoodTruckSpec, scenario, *, beta: float | None = None, model: FoodTruckModel | None = None,
                   world: int | None = None) -> FoodTruckPosterior:
    """Exact step-by-step posterior of ``spec`` on ``scenario`` (a conditioned ``model`` may be
    passed to reuse its tables across rationalities ``beta``)."""
    beta = spec.beta if beta is None else beta
    if spec.model == "publicself":
        return _publicself(spec, scenario, beta)
    m = model if model is not None else spec.condition(scenario, world)
    return _run(m, beta)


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
    true = _run(models[scenario.world], beta)
    own = true.own_belief
    parts = {w: vars(true if w == scenario.world else _run(m, beta))
             for w, m in models.items() if np.any(own[:, w] > 0)}
    mix = _mix(own, parts, ("desire", "belief", "p_desire"))
    return FoodTruckPosterior("publicself", float(beta), scenario.number, mix["desire"], mix["belief"],
                              mix["p_desire"], true.log_evidence, own)


def final(m: FoodTruckModel, beta: float) -> dict[str, np.ndarray]:
    """The last step's desire, initial belief and the student's own final belief (its mean)."""
    r = _run(m, beta)
    return {"desire": r.desire[-1], "belief": r.belief[-1], "own_belief": r.own_belief[-1]}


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
