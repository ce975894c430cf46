"""The paper's episode types (section 5.1), as objective criteria, and the seed search that finds
the shipped episodes.

Each criterion reads only the recorded episode (poses, flags, outcome). All require that the actor
touches a fruit of its target kind first.

* **simple**: the actor sees a target within the first ``8`` steps, the target it touches lies in
  the observer's area, the observer sees the actor at every step, and the episode takes
  ``10`` to ``30`` steps (long enough for a curve, short enough to be direct).
* **blind**: the target the actor touches lies outside the observer's area, the observer sees the
  actor for at least ``4`` steps, and at least one fruit lies inside the area (the paper's episode
  3: something for the observer to look at, while the actor heads elsewhere).
* **misleading**: while the observer watches, the actor first closes in on a fruit of the other
  kind (its distance falls by at least ``1.5`` over the next ``5`` steps, to within ``4`` cells) or
  reverses its turning twice; then it touches a target. The observer sees at least half the steps.

``search(kind, policy)`` rolls out the shipped policy on scenario seeds ``0, 1, 2, ...`` (the
scenario and the policy both seeded by the seed) and returns the first episode that meets the
criterion; the shipped episodes record their seeds and are reproduced by ``publicself episodes``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from ..world.config import WorldConfig
from ..world.episode import Episode, rollout
from ..world.scenario import random_scenario

__all__ = ["EPISODE_TYPES", "classify", "meets", "search", "sweep_episodes", "shipped_episode", "shipped_episode_names", "SHIPPED"]

EPISODE_TYPES = ("simple", "blind", "misleading")

#: The shipped episodes: name -> (type, policy). Files live in ppl_publicself/episodes/.
SHIPPED = {
    "simple_pi_a": ("simple", "pi_a"), "simple_pi_p": ("simple", "pi_p"),
    "blind_pi_a": ("blind", "pi_a"), "blind_pi_p": ("blind", "pi_p"),
    "misleading_pi_a": ("misleading", "pi_a"), "misleading_pi_p": ("misleading", "pi_p"),
}


def _success(ep: Episode) -> bool:
    o = ep.outcome
    return bool(o["terminated"]) and o["touched_kind"] == ep.target


def _touched_inside(ep: Episode) -> bool:
    return bool(ep.flags("observer_sees_fruit")[0][ep.outcome["touched"]])


def is_simple(ep: Episode) -> bool:
    if not _success(ep) or not 10 <= len(ep.actions) <= 30 or not _touched_inside(ep):
        return False
    kinds = np.array([f.kind for f in ep.scenario.fruits])
    sees = ep.flags("actor_sees")[:, kinds == ep.target]
    first = np.flatnonzero(sees.any(1))
    return bool(len(first) and first[0] <= 8 and ep.flags("observer_sees_actor").all())


def is_blind(ep: Episode) -> bool:
    if not _success(ep) or _touched_inside(ep):
        return False
    return bool(ep.flags("observer_sees_actor").sum() >= 4 and ep.flags("observer_sees_fruit")[0].any())


def _approach_other(ep: Episode) -> bool:
    poses = ep.poses
    inside = ep.flags("observer_sees_actor")
    xy = ep.scenario.fruit_xy()
    other = np.array([f.kind != ep.target for f in ep.scenario.fruits])
    d = np.hypot(*(xy[None, other] - poses[:, None, :2]).transpose(2, 0, 1))  # (T+1, n_other)
    for t in range(len(poses) - 5):
        if inside[t] and inside[t + 5] and ((d[t] - d[t + 5] >= 1.5) & (d[t + 5] <= 4.0)).any():
            return True
    return False


def _turn_reversals(ep: Episode) -> int:
    turns = [a for a in ep.actions if a in (2, 3)]
    runs = []
    for a in turns:
        if runs and runs[-1][0] == a:
            runs[-1][1] += 1
        else:
            runs.append([a, 1])
    runs = [r for r in runs if r[1] >= 2]
    return max(0, len(runs) - 1)


def is_misleading(ep: Episode) -> bool:
    if not _success(ep) or ep.flags("observer_sees_actor").mean() < 0.5:
        return False
    return _approach_other(ep) or _turn_reversals(ep) >= 2


_CRITERIA = {"simple": is_simple, "blind": is_blind, "misleading": is_misleading}


def meets(ep: Episode, kind: str) -> bool:
    """Whether ``ep`` meets the criterion of episode type ``kind``."""
    if kind not in _CRITERIA:
        raise InputError("type", kind, f"use one of {', '.join(EPISODE_TYPES)}")
    return _CRITERIA[kind](ep)


def classify(ep: Episode) -> str | None:
    """The first type (simple, blind, misleading) whose criterion ``ep`` meets, or None."""
    for k in EPISODE_TYPES:
        if _CRITERIA[k](ep):
            return k
    return None


def rollout_seed(policy_name: str, seed: int, config: WorldConfig | None = None) -> Episode:
    """The episode of ``policy_name`` on the scenario of ``seed`` (policy seeded by ``seed``)."""
    from ..policies.actors import default_target, load_actor

    cfg = config or WorldConfig()
    target = default_target(policy_name)
    policy = load_actor(policy_name, target=target, config=cfg)
    return rollout(policy, random_scenario(seed, cfg), cfg, target=target, seed=seed)


def search(kind: str, policy: str, *, start: int = 0, limit: int = 5000, extra=None) -> Episode:
    """The first seed from ``start`` whose rollout meets ``kind`` (and ``extra(ep)`` if given)."""
    for seed in range(start, start + limit):
        ep = rollout_seed(policy, seed)
        if meets(ep, kind) and (extra is None or extra(ep)):
            ep.meta = {**ep.meta, "episode_type": kind, "search": {"start": start, "seed": seed, "policy": policy}}
            return ep
    raise InputError("seeds", f"{start}..{start + limit - 1}", f"no {kind} episode of {policy} found; widen the search")


#: First scenario seed of :func:`sweep_episodes` (well past the seeds the shipped episodes came from).
SWEEP_START = 100_000


def sweep_episodes(per_cell: int = 5, *, start: int = SWEEP_START, limit: int = 20_000) -> list[Episode]:
    """A seeded set of ordinary full-world episodes, chosen by a rule rather than by hand.

    For every episode type (simple, blind, misleading) and shipped policy (``pi_a``, ``pi_p``),
    in that order, scenario seeds ``start, start + 1, ...`` are rolled out with the policy and
    typed with :func:`classify`; the first ``per_cell`` seeds whose episode's type is that type
    are kept (a seed may serve both policies). ``per_cell=5`` gives the 30 episodes of the
    inference sweep (``benchmarks/sweep.py``). Each episode's ``meta`` records its name
    (``sweep_<type>_<policy>_<seed>``), type and seed.
    """
    per_cell = int(per_cell)
    if per_cell < 1:
        raise InputError("per_cell", per_cell, "a whole number >= 1 of episodes per (type, policy)")
    out = []
    for policy in ("pi_a", "pi_p"):
        found: dict[str, list[Episode]] = {k: [] for k in EPISODE_TYPES}
        for seed in range(start, start + limit):
            if all(len(v) >= per_cell for v in found.values()):
                break
            ep = rollout_seed(policy, seed)
            kind = classify(ep)
            if kind is not None and len(found[kind]) < per_cell:
                ep.meta = {**ep.meta, "episode_type": kind, "name": f"sweep_{kind}_{policy}_{seed}",
                           "search": {"start": start, "seed": seed, "policy": policy}}
                found[kind].append(ep)
        else:
            raise InputError("seeds", f"{start}..{start + limit - 1}", "too few episodes of some type; widen the search")
        out.extend(ep for k in EPISODE_TYPES for ep in found[k])
    return sorted(out, key=lambda e: (EPISODE_TYPES.index(e.meta["episode_type"]), e.policy, e.seed))


def paper_episode3(ep: Episode) -> bool:
    """The paper's episode 3 situation: an apple inside the observer's area, at least two fruits
    right of the area (which the observer cannot see), and the actor's target reached there."""
    cfg = ep.config
    _, x1, _, _ = cfg.area_bounds()
    xy = ep.scenario.fruit_xy()
    inside = ep.flags("observer_sees_fruit")[0]
    apple_inside = any(f.kind == "apple" and inside[i] for i, f in enumerate(ep.scenario.fruits))
    touched = ep.outcome["touched"]
    return bool(apple_inside and (xy[:, 0] > x1).sum() >= 2 and touched is not None and xy[touched, 0] > x1)


def episodes_dir() -> Path:
    from importlib import resources

    return Path(str(resources.files("ppl_publicself") / "episodes"))


def shipped_episode_names() -> list[str]:
    return list(SHIPPED)


def shipped_episode(name: str) -> Episode:
    """Load a shipped episode by name (``simple_pi_a``, ``blind_pi_p``, ...); ``meta["name"]``
    records the name (posteriors and their ArviZ export carry it)."""
    if name not in SHIPPED:
        raise InputError("episode", name, f"use one of {', '.join(SHIPPED)}")
    ep = Episode.load(episodes_dir() / f"{name}.json")
    ep.meta.setdefault("name", name)
    return ep


def search_all(progress: bool = True) -> dict[str, Episode]:
    """Run the documented search for all six shipped episodes."""
    from tqdm.auto import tqdm

    out = {}
    for name, (kind, policy) in tqdm(SHIPPED.items(), desc="search episodes", disable=not progress):
        extra = paper_episode3 if name == "blind_pi_a" else None
        out[name] = search(kind, policy, extra=extra)
    return out
