"""Episodes for the model and inference tests, found by stated criteria from seeds."""

from __future__ import annotations

import functools

import numpy as np

from ppl_publicself import InputError, WorldConfig, random_scenario, replay, rollout
from ppl_publicself.policies import BeliefActor, HeuristicLikelihood

LIK = HeuristicLikelihood(beta=2.0)


@functools.lru_cache(maxsize=None)
def observed_episodes(config_name: str = "full", n: int = 3, min_observed: int = 4, need_attributed: bool = True):
    """The first ``n`` heuristic-actor rollouts (scenario seeds 0, 1, ...) in which the observer
    sees at least ``min_observed`` actions and (optionally) sees the actor see some fruit."""
    cfg = WorldConfig() if config_name == "full" else WorldConfig.small()
    found = []
    for seed in range(500):
        target = ("apple", "pear")[seed % 2]
        ep = rollout(BeliefActor(LIK, target, cfg), random_scenario(seed, cfg), cfg, target=target, seed=seed)
        inside = ep.flags("observer_sees_actor")
        observed = int((inside[:-1] & inside[1:]).sum())
        attributed = bool(ep.flags("attributed_sees").any())
        if observed >= min_observed and (attributed or not need_attributed):
            found.append(ep)
            if len(found) == n:
                break
    assert len(found) == n, "not enough episodes meet the criteria"
    return tuple(found)


def hand_forward(ep, perspective: str, likelihood, prior=(0.5, 0.5)):
    """An independent forward algorithm over the two intentions for deterministic beliefs,
    written from the episode's recorded flags (not from the model's code)."""
    import torch

    from ppl_publicself.policies.features import phi

    cfg = ep.config
    T = len(ep.actions)
    poses, vel = ep.poses, ep.velocities
    xy = ep.scenario.fruit_xy()
    kinds = np.array([f.kind_index for f in ep.scenario.fruits])
    if perspective == "privateself":
        known = ep.flags("memory")
        observed = np.ones(T, bool)
    else:
        att = ep.flags("attributed_sees")
        known = np.logical_or.accumulate(att, axis=0)
        inside = ep.flags("observer_sees_actor")
        observed = inside[:T] & inside[1:T + 1]
    logw = np.log(np.asarray(prior, float) / np.sum(prior))
    out = []
    for t in range(T):
        if observed[t]:
            for i in range(2):
                f = phi(torch.tensor(poses[t]), torch.tensor(vel[t]),
                        (torch.tensor(xy), torch.tensor(kinds), torch.tensor(known[t])), i,
                        field=(cfg.cols, cfg.rows), speed=cfg.speed, view_range=cfg.view_range)
                logw[i] += float(likelihood(f[None], 1.0)[0, ep.actions[t]])
        p = np.exp(logw - np.logaddexp(logw[0], logw[1]))
        out.append(p)
    return np.array(out)


@functools.lru_cache(maxsize=None)
def seeded_episodes(config_name: str, n: int, start: int = 0, beta: float = 2.0):
    """Episodes of the heuristic actor on scenario seeds ``start, start + 1, ...`` (target apple
    on even seeds, pear on odd ones), every one kept unless the observer never sees an action:
    not picked by hand, so property tests range over whatever the seeds give."""
    cfg = {"full": WorldConfig(), "medium": WorldConfig.medium(), "small": WorldConfig.small()}[config_name]
    lik = HeuristicLikelihood(beta=beta)
    found = []
    for seed in range(start, start + 50 * n):
        target = ("apple", "pear")[seed % 2]
        ep = rollout(BeliefActor(lik, target, cfg), random_scenario(seed, cfg), cfg, target=target, seed=seed)
        inside = ep.flags("observer_sees_actor")
        if (inside[:-1] & inside[1:]).any():
            found.append(ep)
            if len(found) == n:
                break
    assert len(found) == n, "not enough episodes in which the observer sees an action"
    return tuple(found)


def unseen_fruit_moves(ep):
    """Edits of the scenario that move a fruit the observer never sees to another cell it never
    sees, keeping the replayed poses identical."""
    cfg = ep.config
    bx0, bx1, _, _ = cfg.area_bounds()
    inside = ep.flags("observer_sees_fruit")[0]
    for f, fr in enumerate(ep.scenario.fruits):
        if inside[f]:
            continue
        for col in (0, cfg.cols - 1, 1, cfg.cols - 2):
            for row in range(cfg.rows):
                cell = (row, col)
                if cell == tuple(fr.cell) or any(tuple(g.cell) == cell for g in ep.scenario.fruits) \
                        or cell == tuple(ep.scenario.actor_cell):
                    continue
                try:
                    sc = ep.scenario.with_fruit(f, cell=cell, config=cfg)
                except InputError:
                    continue
                new = replay(sc, ep.actions, cfg, target=ep.target)
                if len(new.actions) == len(ep.actions) and np.array_equal(new.poses, ep.poses):
                    yield f, new
