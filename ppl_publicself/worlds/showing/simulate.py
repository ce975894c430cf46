"""Simulated demonstrations of the doing and showing actors, summarised as people's are.

:func:`demo_stats` gives one demonstration's summary statistics as the data README's table (a)
defines them (``steps``: actions; ``prop_safe``: the share of its rows, one per action at the state
it was taken in, on a safe coloured tile, the white start row counted; ``dangerous_entries``: moves
into a dangerous tile; ``revisits``: rows at a state visited earlier in the episode;
``any_revisit``; ``safe_touched``: the share of the safe colours stepped on, for rfs with one or
more). :func:`table_a` averages them within participant, then across participants, with a
percentile-bootstrap interval over participants (10,000 resamples, seeded), as the README does.

:func:`simulate` draws pseudo-participants, each with one demonstration of every rf, from the
doing actor (Boltzmann on value iteration) or the showing actor (Boltzmann on its horizon search
at the naive observer's belief, updated after every move), at the settings fitted on people.
"""

from __future__ import annotations

import math

import numpy as np

from ...errors import InputError
from .grid import Grid, rf_safe
from .planning import DoingActor, boltzmann

__all__ = ["STATS", "MAX_MOVES", "demo_stats", "table_a", "simulate"]

#: the statistics of table (a), in its order
STATS = ("steps", "prop_safe", "dangerous_entries", "revisits", "any_revisit", "safe_touched")
#: a simulated demonstration that has not reached the goal after this many moves is stopped
MAX_MOVES = 40


def demo_stats(grid: Grid, rf: str, states, actions) -> dict:
    """Table (a)'s statistics of one demonstration: ``states`` the state indices before each
    action, ``actions`` the action indices."""
    safe = rf_safe(rf)
    col = grid.colour_index
    states = [int(s) for s in states]
    is_safe = [col[s] >= 0 and safe[col[s]] for s in states]
    nxt = [int(grid.next_state[s, a]) for s, a in zip(states, actions)]
    seen, revisits = set(), 0
    for s in states:
        revisits += s in seen
        seen.add(s)
    n_safe = sum(safe)
    touched = {int(col[s]) for s in states if col[s] >= 0 and safe[col[s]]}
    return {"steps": len(states), "prop_safe": float(np.mean(is_safe)) if states else math.nan,
            "dangerous_entries": sum(col[n] >= 0 and not safe[col[n]] for n in nxt), "revisits": revisits,
            "any_revisit": float(revisits > 0), "safe_touched": len(touched) / n_safe if n_safe else math.nan}


def table_a(rows: list[dict], seed: int = 0, n_boot: int = 10_000) -> dict:
    """``{stat: (mean, lo, hi)}`` over ``rows`` (each with ``participant`` and the :data:`STATS`):
    the mean within participant (NaNs skipped), then across participants, with a 95% percentile
    bootstrap interval over participants."""
    parts = sorted({r["participant"] for r in rows})
    out = {}
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(parts), (n_boot, len(parts))) if parts else None
    for k in STATS:
        per = np.array([np.nanmean([r[k] for r in rows if r["participant"] == p] or [math.nan]) for p in parts])
        if not len(per):
            out[k] = (math.nan, math.nan, math.nan)
            continue
        boots = np.nanmean(per[idx], 1)
        out[k] = (float(np.nanmean(per)), float(np.percentile(boots, 2.5)), float(np.percentile(boots, 97.5)))
    return out


def simulate(grid: Grid, model: str, *, beta: float, n_participants: int = 10, seed: int = 0, showing_actor=None,
             progress: bool = False) -> list[dict]:
    """``n_participants`` pseudo-participants of ``model`` (``"doing"`` or ``"showing"``; the
    latter needs ``showing_actor``, a :class:`~.fit.PolicyCache` or :class:`~.showing.ShowingActor`
    with its lambda), each demonstrating every rf once at inverse temperature ``beta``, from
    ``numpy.random.default_rng(seed)``. One row per demonstration: ``participant``, ``rf``,
    ``reached`` (the goal within :data:`MAX_MOVES`) and the :data:`STATS`."""
    from tqdm.auto import tqdm

    rng = np.random.default_rng(seed)
    if model == "doing":
        lp_all = boltzmann(DoingActor(grid).Q, beta)
    elif model != "showing" or showing_actor is None:
        raise InputError("model", model, "'doing', or 'showing' with its showing_actor")
    else:
        actor = getattr(showing_actor, "actor", showing_actor)  # the belief update (a PolicyCache holds one)
    nxt = grid.next_state  # (a property that builds the table: once, not at every move)
    rows = []
    for i in tqdm(range(n_participants), desc=f"simulated {model} teachers", unit="teacher", disable=not progress):
        for r, rf in enumerate(grid.rfs):
            s, states, actions = grid.start_state, [], []
            logb = actor.prior if model == "showing" else None
            while s != grid.goal_state and len(actions) < MAX_MOVES:
                lp = lp_all[r, s] if model == "doing" else boltzmann(showing_actor.q(rf, s, logb)[None], beta)[0]
                p = np.exp(lp)
                a = int(rng.choice(len(p), p=p / p.sum()))
                if model == "showing":
                    logb = actor.update(logb, s, a)
                states.append(s)
                actions.append(a)
                s = int(nxt[s, a])
            rows.append({"participant": f"{model}{i}", "rf": rf, "reached": s == grid.goal_state,
                         **demo_stats(grid, rf, states, actions)})
    return rows
