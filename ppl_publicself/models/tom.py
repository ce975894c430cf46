"""One generative program for PrivateSelf, BToM and PublicSelf.

The story, for a subject (actor or observer) reasoning about the actor's mind:

1. ``iota ~ Categorical(prior)``: the intention (apple or pear), fixed by the desire
   (``P(iota_a | r_a) = P(iota_p | r_p) = 1``), static over the episode.
2. ``cell_f ~ Categorical(cell_prior_f)`` for each fruit whose cell the subject does not observe,
   with a factor that forbids two fruits in one cell: the part of the layout ``L`` the subject
   has not seen (for PublicSelf, what the actor has not seen, mapped to what the observer would
   see: ``o1`` is the part of ``L`` inside the observer's area).
3. For each step ``t``, the attributed belief ``b_t`` (which fruits the actor knows) evolves
   from ``b_{t-1}``:

   * ``deterministic`` (the paper): while the subject sees the actor, a fruit becomes known when
     it lies in the (assumed) view cone and the subject can see it too: the rejection update over
     shared observations;
   * ``probabilistic``: ``notice_{t,f} ~ Bernoulli(p)``, with ``p = p_detect`` for an unknown fruit
     in the assumed cone at its hypothesised cell, and, on the step the actor comes back into
     view after being unseen, ``q_away`` for unknown fruits on the side it was away on.
4. Each action the subject sees is ``a_t ~ Categorical(likelihood(phi(pose_t, b_t), iota))``,
   observed.

The program is written as ``init(state, num_particles)`` and ``step(state, t)`` (the protocol
of Pyro's ``SMCFilter``), with the particles in a plate at dim -1 and the intention kept
enumerated by Pyro (``infer={"enumerate": "parallel"}``) at dim -2. Latent sites are ordinary
``pyro.sample`` statements: an inference engine may sample them (importance sampling) or
enumerate them (exact). This module imports no inference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import pyro
import pyro.distributions as dist
import torch

from ..errors import InputError
from ..policies.features import phi
from ..world import geometry
from .evidence import Evidence

__all__ = ["ModelSettings", "TheoryOfMindModel", "BELIEF_MODES", "INTENTIONS"]

BELIEF_MODES = ("deterministic", "probabilistic")
INTENTIONS = ("apple", "pear")
_FAR = -1.0e3  # where a fruit "elsewhere" is put: never in any cone, never read (masked as unknown)


@dataclass(frozen=True)
class ModelSettings:
    """Settings of a theory-of-mind model (everything but the episode)."""

    perspective: str
    """``privateself``, ``btom`` or ``publicself``."""
    belief: str = "deterministic"
    """``deterministic`` (the paper's rejection update) or ``probabilistic`` (perception latents)."""
    likelihood: object = None
    """An action likelihood ``(features, rationality) -> log-probs (..., 5)``."""
    rationality: float = 1.0
    """Scales the likelihood's logits (Boltzmann inverse temperature)."""
    prior: tuple[float, float] = (0.5, 0.5)
    """Prior over the intentions (apple, pear)."""
    p_detect: float = 0.8
    """Probabilistic mode: chance the actor notices an unknown fruit that is in its cone at a step."""
    q_away: float = 0.5
    """Probabilistic mode: chance the actor noticed an unknown fruit on the side where it was
    out of the observer's sight, judged when it comes back into view."""
    name: str = field(default="", compare=False)


class TheoryOfMindModel:
    """The generative program of :mod:`ppl_publicself.models.tom`, conditioned on one
    :class:`~ppl_publicself.models.evidence.Evidence`. Engines call :meth:`init` then :meth:`step`
    for ``t = 0 .. n_steps - 1``."""

    #: event dims of the state tensors the engines carry per particle
    state_event_dims = {"cell": 1, "known": 1}

    def __init__(self, settings: ModelSettings, evidence: Evidence):
        self.settings = settings
        self.evidence = ev = evidence
        cfg = ev.config
        self.field = (cfg.cols, cfg.rows)
        self.speed, self.view_range = cfg.speed, cfg.view_range
        C = ev.cells_xy.shape[0]
        self.cells_xy = torch.cat([ev.cells_xy, torch.full((1, 2), _FAR, dtype=ev.cells_xy.dtype)], 0)
        self.bucket = C  # index of "elsewhere"
        self.visible_cell = torch.cat([ev.observer_visible_cell, torch.zeros(1, dtype=torch.bool)])
        self.side_of_cell = torch.cat([ev.side_of_cell, torch.full((1,), -2, dtype=torch.long)])
        prior = ev.cell_prior.clone()
        latent = ~ev.revealed
        self.latent = [int(f) for f in torch.nonzero(latent).flatten()]
        probs = torch.cat([prior, torch.zeros(prior.shape[0], 1, dtype=prior.dtype)], 1)
        if settings.belief == "deterministic" and self.latent:
            # only cells where a fruit could ever become attributed matter; the rest is one bucket
            att = self._attributable_cells()
            keep = torch.cat([att, torch.zeros(1, dtype=torch.bool)])
            rest = (probs * (~keep)).sum(1, keepdim=True)
            probs = torch.where(keep, probs, torch.zeros_like(probs))
            probs[:, self.bucket] = rest[:, 0]
        self.cell_probs = probs
        with torch.no_grad():
            self.cell_logits = torch.log(probs)  # exact zeros stay impossible (-inf), not clamped
        lp = torch.tensor(settings.prior, dtype=torch.float64)
        self.intention_probs = lp / lp.sum()

    # ------------------------------------------------------------------ helpers
    def _attributable_cells(self) -> torch.Tensor:
        ev = self.evidence
        w = ev.witnessed
        if not bool(w.any()):
            return torch.zeros(ev.cells_xy.shape[0], dtype=torch.bool)
        poses = ev.poses[w]
        v = geometry.visible(poses[:, None, :2], poses[:, None, 2], ev.cells_xy[None], ev.cone_fov, ev.cone_range,
                             ev.walls)
        return v.any(0) & ev.observer_visible_cell

    def _in_cone(self, t: int, xy: torch.Tensor) -> torch.Tensor:
        ev = self.evidence
        pose = ev.poses[t]
        return geometry.visible(pose[:2], pose[2], xy, ev.cone_fov, ev.cone_range, ev.walls)

    # ------------------------------------------------------------------ the program
    def init(self, state: dict, num_particles: int) -> None:
        """Sample the intention (enumerated) and the unobserved part of the layout."""
        ev = self.evidence
        state["iota"] = pyro.sample("iota", dist.Categorical(self.intention_probs),
                                    infer={"enumerate": "parallel"})
        F = ev.n_fruits
        cols = []
        with pyro.plate("particles", num_particles, dim=-1):
            for f in range(F):
                if f in self.latent:
                    c = pyro.sample(f"cell_{f}", dist.Categorical(logits=self.cell_logits[f]))
                else:
                    c = ev.cell[f].expand(num_particles)
                cols.append(c)
            cols = torch.broadcast_tensors(*cols)
            cell = torch.stack(cols, -1)
            if len(self.latent) > 1:
                same = (cell[..., :, None] == cell[..., None, :]) & (cell[..., :, None] != self.bucket)
                same = same & ~torch.eye(F, dtype=torch.bool)
                pyro.factor("distinct_cells", torch.where(same.any(-1).any(-1), -math.inf, 0.0).double())
        state["cell"] = cell
        state["known"] = torch.zeros(cell.shape, dtype=torch.bool)

    def step(self, state: dict, t: int) -> None:
        """Update the attributed belief at step ``t`` and observe action ``t`` if the subject sees it."""
        ev, s = self.evidence, self.settings
        if not bool(ev.witnessed[t]):
            return
        cell, known = state["cell"], state["known"]
        xy = self.cells_xy[cell]
        in_cone = self._in_cone(t, xy)
        with pyro.plate("particles", known.shape[-2], dim=-1):
            if s.belief == "deterministic":
                known = known | (in_cone & self.visible_cell[cell])
            else:
                p = in_cone.to(torch.float64) * s.p_detect
                side = int(ev.reentry_side[t])
                if side >= 0:
                    away = (self.side_of_cell[cell] == side).to(torch.float64) * s.q_away
                    p = 1.0 - (1.0 - p) * (1.0 - away)
                p = torch.where(known, torch.zeros_like(p), p)
                cols = list(known.unbind(-1))
                for f in range(ev.n_fruits):
                    if bool((p[..., f] > 0).any()):
                        pf = p[..., f]
                        # a two-way Categorical rather than a Bernoulli: probability 0 stays exactly 0
                        logits = torch.log(torch.stack([1.0 - pf, pf], -1))
                        n = pyro.sample(f"notice_{t}_{f}", dist.Categorical(logits=logits, validate_args=False))
                        cols[f] = cols[f] | n.bool()
                known = torch.stack(torch.broadcast_tensors(*cols), -1)
            state["known"] = known
            if bool(ev.action_observed[t]):
                feats = phi(ev.poses[t], ev.velocities[t], (xy, ev.kinds, known), state["iota"],
                            field=self.field, speed=self.speed, view_range=self.view_range)
                logp = s.likelihood(feats, s.rationality)
                if logp.shape[-1] != 5:
                    raise InputError("likelihood", tuple(logp.shape), "must return log-probabilities of the 5 actions")
                pyro.sample(f"action_{t}", dist.Categorical(logits=logp, validate_args=False), obs=ev.actions[t])

    # ------------------------------------------------------------------ summaries
    def summaries(self, state: dict) -> dict[str, torch.Tensor]:
        """Per-particle quantities the results report: ``known`` (N, F) and, for each kind and
        side outside the observer's area (left, right), whether such a fruit lies there (N, 2, 2)."""
        ev = self.evidence
        side = self.side_of_cell[state["cell"]]
        kinds = ev.kinds
        out = torch.zeros(side.shape[:-1] + (2, 2), dtype=torch.bool)
        for k in range(2):
            for sd in range(2):
                out[..., k, sd] = ((side == sd) & (kinds == k)).any(-1)
        return {"known": state["known"], "kind_side": out}
