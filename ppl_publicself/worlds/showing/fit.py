"""The doing and showing models against people's demonstrations and learners' judgments.

**Action values, once.** Neither actor's action values depend on its inverse temperature: the
doing actor's ``Q(s, a)`` comes from value iteration, the showing actor's ``Q(s, b, a)`` from the
horizon search of :class:`~.showing.ShowingActor` at the demonstration's states and the naive
observer's exact beliefs there (which depend on the path only, not on the teacher). So
:func:`score_demos` computes, per demonstration, ``(T, R, A)`` tables of both actors' values under
every rf (the sophisticated observer needs all 8; the demonstrator side the true one), once per
showing setting (one per belief weight ``lam`` of :data:`LAMS`); a Boltzmann policy at any
``beta`` is then cheap. Equal ``(rf, state, belief)`` roots, the shared prefixes of
demonstrations, are searched once (:class:`PolicyCache`).

**Demonstrators.** :func:`held_out` fits each model's ``beta`` over :data:`BETAS` (the showing
model's ``lam`` over :data:`LAMS` with it; its other settings are the authors') by
leave-one-participant-out cross-validation (the setting maximising the summed log-likelihood of
every other participant's demonstrations, both conditions together) and scores the held-out
participant's demonstrations at it.

**Observers.** :func:`observer_p_safe` runs the naive observer (a doing teacher at ``beta``) and the
sophisticated one (a showing teacher at ``lam``, ``beta``) on the shared exact engine
(:func:`~.infer.observe`): P(colour safe) after the whole demonstration.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .grid import ACTIONS, Grid
from .observer import ObserverModel
from .planning import DoingActor, boltzmann
from .showing import ShowingActor, ShowingSettings, naive_beliefs

__all__ = ["BETAS", "LAMS", "MODELS", "OBSERVERS", "DemoScores", "PolicyCache", "score_demos", "loglik",
           "candidates", "grid_fit", "held_out", "discount_control", "full_fits", "observer_p_safe"]

#: the inverse temperatures the fits choose from (both models): 2**(-5 .. 5) in half powers (21 values)
BETAS = tuple(float(2.0 ** k) for k in np.arange(-5.0, 5.01, 0.5))
#: the demonstrator models, and the observers
MODELS = ("doing", "showing")
OBSERVERS = ("naive", "sophisticated")
#: the belief weights (lambda) the fit chooses from for the showing actor (50: the authors')
LAMS = (2.0, 8.0, 50.0)
#: above this many search nodes the showing actor's memo is cleared (the roots stay cached)
MEMO_LIMIT = 1_500_000


class PolicyCache:
    """The showing actor's root values ``q(rf, s, b)`` per ``(rf, state, belief)``, kept for the
    whole run (shared prefixes are searched once); the actor's deep memo is cleared when it
    exceeds :data:`MEMO_LIMIT` nodes, so memory stays bounded."""

    def __init__(self, actor: ShowingActor):
        self.actor, self._roots = actor, {}

    def q(self, rf: str, s: int, logb: np.ndarray) -> np.ndarray:
        key = (rf, int(s), np.round(logb, 9).tobytes())
        hit = self._roots.get(key)
        if hit is None:
            if len(self.actor._memo) > MEMO_LIMIT:
                self.actor._memo.clear()
            hit = self._roots[key] = self.actor.q(rf, s, logb)
        return hit


@dataclass
class DemoScores:
    """One demonstration's action values: ``doing_q`` ``(T, R, A)`` at its states and
    ``showing_q[lam]`` the same of the showing actor with belief weight ``lam`` (at the naive
    observer's beliefs there), ``actions`` (T,) indices, ``r`` the index of its true rf."""

    demo: object
    r: int
    actions: np.ndarray
    doing_q: np.ndarray
    showing_q: dict


def score_demos(grid: Grid, demos, settings: ShowingSettings | None = None, *, lams=None, progress: bool = True,
                doing: DoingActor | None = None, workers: int | None = None, scheduler: str | None = None,
                client=None) -> list[DemoScores]:
    """The two actors' value tables for every demonstration of ``demos``: the showing actor with
    ``settings``, once for each belief weight of ``lams`` (default the settings' own).

    The showing actor's search is one task per (belief weight, rf): that rf's values at every
    demonstration's states and naive-observer beliefs, in order, with a search memo of its own.
    The tasks run here, on a local Dask cluster of ``workers`` processes, on the cluster at
    ``scheduler`` or on ``client`` (:func:`ppl_publicself.parallel.map_tasks`); the tasks do not
    depend on where they run, so the tables are the same bits in every case. A progress bar
    counts finished tasks."""
    from ...parallel import map_tasks

    settings = settings or ShowingSettings()
    lams = (settings.lam,) if lams is None else tuple(float(x) for x in lams)
    doing = DoingActor(grid) if doing is None else doing
    demos = list(demos)
    paths = [(d.state_indices(grid), d.action_indices()) for d in demos]
    update = ShowingActor(grid, settings)  # the naive observer's belief update, the same for every lam
    beliefs = [naive_beliefs(update, s, a) for s, a in paths]
    states = np.array([si for s, _ in paths for si in s], dtype=np.int64)
    logbs = np.stack([b for bs in beliefs for b in bs]) if len(states) else np.zeros((0, len(grid.rfs)))
    tasks = [(grid, replace(settings, lam=lam), rf, states, logbs) for lam in lams for rf in grid.rfs]
    # a task's cost is its search: larger for larger belief weights (more of the tree is worth searching)
    values = map_tasks(_rf_values, tasks, star=True, workers=workers, scheduler=scheduler, client=client,
                       desc="showing actor", progress=progress, cost=[lam for lam in lams for _ in grid.rfs])
    R = len(grid.rfs)
    out, at = [], 0
    for d, (s, a) in zip(demos, paths):
        T = len(s)
        sq = {lam: np.stack([values[i * R + r][at:at + T] for r in range(R)], 1) for i, lam in enumerate(lams)}
        out.append(DemoScores(d, grid.rfs.index(d.rf), np.array(a), doing.Q[:, list(s), :].transpose(1, 0, 2), sq))
        at += T
    return out


def _rf_values(grid: Grid, settings: ShowingSettings, rf: str, states: np.ndarray, logbs: np.ndarray) -> np.ndarray:
    """(P, A) the showing actor's root values under ``rf`` at every ``(states[i], logbs[i])``, in
    order, with one :class:`PolicyCache` (one task of :func:`score_demos`)."""
    cache = PolicyCache(ShowingActor(grid, settings))
    if len(states) == 0:
        return np.zeros((0, len(ACTIONS)))
    return np.stack([cache.q(rf, int(s), b) for s, b in zip(states, logbs)])


def loglik(q: np.ndarray, actions: np.ndarray, beta: float) -> float:
    """``sum_t log P(actions[t])`` under the Boltzmann policy of ``q`` (T, A) at ``beta``."""
    lp = boltzmann(q, beta)
    return float(lp[np.arange(len(actions)), actions].sum())


def _q(sc: DemoScores, model: str, lam) -> np.ndarray:
    return sc.doing_q if model == "doing" else sc.showing_q[lam]


def _table(scores: list[DemoScores], model: str, betas=BETAS, lam=None) -> np.ndarray:
    """(n_demos, n_betas) the log-likelihood of every demonstration under ``model`` at every beta."""
    return np.array([[loglik(_q(sc, model, lam)[:, sc.r, :], sc.actions, b) for b in betas] for sc in scores])


def candidates(scores: list[DemoScores], betas=BETAS) -> dict:
    """``{model: (ll, labels)}``: the log-likelihood (n_demos, K) of every demonstration under
    each of the model's K settings, and the settings (``{"lam", "beta"}``; doing has no lam)."""
    lams = tuple(scores[0].showing_q) if scores else ()
    doing = (_table(scores, "doing", betas), [{"lam": None, "beta": float(b)} for b in betas])
    showing = (np.hstack([_table(scores, "showing", betas, lam) for lam in lams]),
               [{"lam": lam, "beta": float(b)} for lam in lams for b in betas])
    return {"doing": doing, "showing": showing}


def grid_fit(ll: np.ndarray, betas=BETAS) -> float:
    """The beta of ``betas`` maximising the summed log-likelihood ``ll`` (n_demos, n_betas)."""
    return float(betas[int(np.argmax(ll.sum(0)))])


def held_out(scores: list[DemoScores], betas=BETAS, models: dict | None = None) -> list[dict]:
    """Per demonstration and model, the held-out log-likelihood: the model's setting (``beta``;
    for showing ``lam`` too) fitted on every other participant's demonstrations. One dict per
    row of ``demonstrations.csv`` (plus the fitted ``beta`` and ``lam``). ``models``: other
    ``{name: (ll, labels)}`` to score the same way (default the two of :func:`candidates`)."""
    parts = np.array([sc.demo.participant for sc in scores])
    rows = []
    for model, (ll, labels) in (candidates(scores, betas) if models is None else models).items():
        for p in dict.fromkeys(parts):
            train, test = parts != p, np.flatnonzero(parts == p)
            k = int(np.argmax(ll[train].sum(0))) if train.any() else 0
            for i in test:
                d = scores[i].demo
                rows.append({"participant": d.participant, "cond": d.cond, "rf": d.rf, "model": model,
                             "loglik": float(ll[i, k]), "n_actions": len(d), **labels[k]})
    return rows


def discount_control(grid: Grid, scores: list[DemoScores], discount: float, betas=BETAS) -> dict:
    """``{"doing_discount": (ll, labels)}``: the doing actor planning with the showing actor's
    ``discount`` instead of the task's (the showing actor with no belief term, exactly), for
    :func:`held_out`. The showing model differs from it by the belief term alone."""
    g = replace(grid, rewards=replace(grid.rewards, discount=float(discount)))
    Q = DoingActor(g).Q
    ll = np.array([[loglik(Q[sc.r][list(sc.demo.state_indices(grid)), :], sc.actions, b) for b in betas]
                   for sc in scores])
    return {"doing_discount": (ll, [{"lam": None, "beta": float(b)} for b in betas])}


def full_fits(scores: list[DemoScores], betas=BETAS) -> dict:
    """Each model's setting fitted on every demonstration, and on each condition's alone."""
    conds = np.array([sc.demo.cond for sc in scores])
    out = {}
    for model, (ll, labels) in candidates(scores, betas).items():
        out[model] = {"all": labels[int(np.argmax(ll.sum(0)))],
                      **{c: labels[int(np.argmax(ll[conds == c].sum(0)))] for c in ("do", "show")
                         if (conds == c).any()}}
    return out


def observer_p_safe(grid: Grid, scores: list[DemoScores], naive: dict, sophisticated: dict, *,
                    progress: bool = True) -> dict:
    """``{observer: (n_demos, 3)}`` P(orange, purple, cyan safe) after each whole demonstration:
    the naive observer inverts a doing teacher at ``naive["beta"]``, the sophisticated one a
    showing teacher (the same search) at ``sophisticated["lam"]`` and ``["beta"]``; both exact
    (the shared Enumeration)."""
    from tqdm.auto import tqdm

    from .infer import observe

    out = {o: [] for o in OBSERVERS}
    for sc in tqdm(scores, desc="observers", unit="demo", disable=not progress):
        for name, q, beta in (("naive", sc.doing_q, naive["beta"]),
                              ("sophisticated", sc.showing_q[sophisticated["lam"]], sophisticated["beta"])):
            model = ObserverModel(boltzmann(q, beta), sc.actions, grid.safe_table, grid.rfs,
                                  name=f"showing/{name}")
            out[name].append(observe(model).p_safe[-1])
    return {k: np.array(v) for k, v in out.items()}
