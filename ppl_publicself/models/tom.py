"""One generative program for PrivateSelf, BToM and PublicSelf.

The story, for a subject (actor or observer) reasoning about the actor's mind:

1. ``iota ~ Categorical(prior)``: the intention (apple or pear), fixed by the desire
   (``P(iota_a | r_a) = P(iota_p | r_p) = 1``), static over the episode.
2. The layout ``L``: each fruit's cell has a prior ``cell_prior_f`` (a point mass where the
   subject sees the fruit; for PublicSelf, what the actor has not seen, mapped to what the
   observer would see: ``o1`` is the part of ``L`` inside the observer's area). Fruits are placed
   independently.
3. For each step ``t``, the attributed belief ``b_t`` (which fruits the actor knows) evolves
   from ``b_{t-1}``. A fruit at cell ``c`` that the actor does not know yet is noticed with
   probability ``q_t(c)``:

   * ``deterministic`` (the paper): ``q_t(c) = 1`` if ``c`` is in the (assumed) view cone while
     the subject sees the actor and the subject can see ``c`` too (the rejection update over
     shared observations), else 0;
   * ``probabilistic``: ``q_t(c) = 1 - (1 - p_detect [c in cone]) (1 - q_away [c on the side
     the actor comes back from])``: the actor may miss a fruit in its cone, and may have found
     one while it was out of the observer's sight.
4. Each action the subject sees is ``a_t ~ Categorical(likelihood(phi(pose_t, b_t), iota))``,
   observed.

A fruit's cell matters to the actions only once the fruit is known, so the program draws it
*when the fruit is first noticed*, from its exact conditional: ``notice_{t,f} ~ Bernoulli(pi_{t,f})``
with ``pi_{t,f} = sum_c w_{t,f}(c) q_t(c)``, where ``w_{t,f}`` is the prior of the cell given that
the fruit went unnoticed so far (``w_{t+1,f}`` proportional to ``w_{t,f} (1 - q_t)``), then
``where_{t,f} ~ Categorical(w_{t,f} q_t)`` gives its cell. This is the same joint distribution as drawing every
cell at the start, written so that samplers never waste particles on cells that no observation
touches.

The program is written as ``init(state, num_particles)`` and ``step(state, t)`` (the protocol
of Pyro's ``SMCFilter``), with the particles in a plate at dim -1 and the intention kept
enumerated by Pyro (``infer={"enumerate": "parallel"}``) at dim -2. Latent sites are ordinary
``pyro.sample`` statements: an inference engine may sample them (importance sampling) or
enumerate them (exact). This module imports no inference.
"""

from __future__ import annotations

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
    state_event_dims = {"cell": 1, "known": 1, "noticed_at": 1, "loglik": 1}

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
        F = ev.n_fruits
        prior = torch.cat([ev.cell_prior.clone(), torch.zeros(F, 1, dtype=ev.cell_prior.dtype)], 1)
        for f in range(F):
            if bool(ev.revealed[f]):
                prior[f] = 0.0
                prior[f, int(ev.cell[f])] = 1.0
        self.latent = [int(f) for f in torch.nonzero(~ev.revealed).flatten()]
        lp = torch.tensor(settings.prior, dtype=torch.float64)
        self.intention_probs = lp / lp.sum()
        # per witnessed step: q_t(c), the chance an unknown fruit at c is noticed, and per fruit the
        # prior of its cell given it went unnoticed so far (w), the chance to notice it now (pi)
        T = ev.n_steps
        self.q = torch.zeros(T, C + 1, dtype=torch.float64)
        self.w = torch.zeros(T + 1, F, C + 1, dtype=torch.float64)
        self.pi = torch.zeros(T, F, dtype=torch.float64)
        w = prior.clone()
        cone = self._cone_cells()
        for t in range(T):
            self.w[t] = w
            if not bool(ev.witnessed[t]):
                continue
            if settings.belief == "deterministic":
                q = (cone[t] & self.visible_cell).to(torch.float64)
            else:
                q = cone[t].to(torch.float64) * settings.p_detect
                side = int(ev.reentry_side[t])
                if side >= 0:
                    away = (self.side_of_cell == side).to(torch.float64) * settings.q_away
                    q = 1.0 - (1.0 - q) * (1.0 - away)
            self.q[t] = q
            self.pi[t] = (w * q).sum(-1).clamp(0.0, 1.0)
            rest = w * (1.0 - q)
            tot = rest.sum(-1, keepdim=True)
            w = torch.where(tot > 0, rest / torch.where(tot > 0, tot, torch.ones_like(tot)), w)
        self.w[T] = w
        self._tables: dict = {}  # (t, f) -> where a fruit noticed at t may be, see _notice_table

    def _notice_table(self, t: int, f: int):
        """Cells where fruit ``f`` may be noticed at step ``t`` and their probabilities, given
        that it is noticed then and went unnoticed before."""
        key = (t, f)
        if key not in self._tables:
            wq = self.w[t, f] * self.q[t]
            support = torch.nonzero(wq > 0).flatten()
            self._tables[key] = (support, wq[support] / wq[support].sum())
        return self._tables[key]

    def _cone_cells(self) -> torch.Tensor:
        """(T, C + 1) bool: cells in the (assumed) cone at each witnessed step (bucket: never)."""
        ev = self.evidence
        T = ev.n_steps
        out = torch.zeros(T, self.cells_xy.shape[0], dtype=torch.bool)
        w = torch.nonzero(ev.witnessed).flatten()
        if len(w):
            poses = ev.poses[w]
            v = geometry.visible(poses[:, None, :2], poses[:, None, 2], ev.cells_xy[None], ev.cone_fov,
                                 ev.cone_range, ev.walls)
            out[w, :-1] = v
        return out

    # ------------------------------------------------------------------ the program
    def init(self, state: dict, num_particles: int) -> None:
        """Sample the intention (enumerated); no fruit is known and none placed yet."""
        ev = self.evidence
        state["iota"] = pyro.sample("iota", dist.Categorical(self.intention_probs),
                                    infer={"enumerate": "parallel"})
        shape = (num_particles, ev.n_fruits)
        state["cell"] = torch.full(shape, self.bucket, dtype=torch.long)
        state["known"] = torch.zeros(shape, dtype=torch.bool)
        state["noticed_at"] = torch.full(shape, ev.n_steps, dtype=torch.long)
        state["loglik"] = torch.zeros(num_particles, 2, dtype=torch.float64)  # per intention, for rejuvenation

    def step(self, state: dict, t: int) -> None:
        """Update the attributed belief at step ``t`` and observe action ``t`` if the subject sees it."""
        ev, s = self.evidence, self.settings
        if not bool(ev.witnessed[t]):
            return
        cell, known = state["cell"], state["known"]
        N = known.shape[-2]
        cells, knowns = list(cell.unbind(-1)), list(known.unbind(-1))
        times = list(state["noticed_at"].unbind(-1))
        with pyro.plate("particles", N, dim=-1):
            for f in range(ev.n_fruits):
                pi = float(self.pi[t, f])
                if pi <= 0.0 or bool(knowns[f].all()):
                    continue  # nothing to notice: no site
                # one site per fruit and step: 0 = not noticed (or already known), i > 0 = noticed now
                # at cell support[i - 1], drawn from the prior given unnoticed so far times q_t
                support, pick = self._notice_table(t, f)
                p = torch.where(knowns[f], torch.zeros((), dtype=torch.float64), self.pi[t, f])
                # a two-way Categorical rather than a Bernoulli: probability 0 stays exactly 0
                n = pyro.sample(f"notice_{t}_{f}", dist.Categorical(logits=torch.log(torch.stack([1.0 - p, p], -1)),
                                                                    validate_args=False))
                noticed = n == 1
                if len(support) > 1:
                    # where it is, if noticed now: the prior given unnoticed so far, times q_t (the
                    # same for every particle; drawn for all, used where noticed)
                    k = pyro.sample(f"where_{t}_{f}", dist.Categorical(probs=pick, validate_args=False))
                    c = support[k]
                else:
                    c = support[0]
                cells[f] = torch.where(noticed, c, cells[f])
                times[f] = torch.where(noticed, torch.tensor(t), times[f])
                knowns[f] = knowns[f] | noticed
            cell = torch.stack(torch.broadcast_tensors(*cells), -1)
            known = torch.stack(torch.broadcast_tensors(*knowns), -1)
            state["cell"], state["known"] = cell, known
            state["noticed_at"] = torch.stack(torch.broadcast_tensors(*times), -1)
            if bool(ev.action_observed[t]):
                xy = self.cells_xy[cell]
                feats = phi(ev.poses[t], ev.velocities[t], (xy, ev.kinds, known), state["iota"],
                            field=self.field, speed=self.speed, view_range=self.view_range)
                logp = s.likelihood(feats, s.rationality)
                if logp.shape[-1] != 5:
                    raise InputError("likelihood", tuple(logp.shape), "must return log-probabilities of the 5 actions")
                act = pyro.sample(f"action_{t}", dist.Categorical(logits=logp, validate_args=False), obs=ev.actions[t])
                la = logp.gather(-1, act.reshape(1).expand(logp.shape[:-1] + (1,)))[..., 0].to(torch.float64)
                # (*E, 2, N) -> (*E, 1, N, 2): the per-intention running log-likelihood of each particle
                state["loglik"] = state["loglik"] + la.movedim(-2, -1).unsqueeze(-3)

    # ------------------------------------------------------------------ rejuvenation
    def history_loglik(self, cell: torch.Tensor, noticed_at: torch.Tensor, t: int, start: int = 0) -> torch.Tensor:
        """Sum over the observed actions ``start .. t`` of their log-likelihood, per particle and
        intention ``(N, 2)``, for placed cells ``cell`` (N, F) noticed at ``noticed_at`` (N, F)."""
        ev, s = self.evidence, self.settings
        obs = ev.action_observed[: t + 1].clone()  # observed implies witnessed
        obs[:start] = False
        steps = torch.nonzero(obs).flatten()
        N = cell.shape[0]
        if len(steps) == 0:
            return torch.zeros(N, 2, dtype=torch.float64)
        known = noticed_at[None] <= steps[:, None, None]  # (S, N, F)
        xy = self.cells_xy[torch.where(known, cell[None], torch.full_like(cell[None], self.bucket))]
        iota = torch.arange(2).reshape(2, 1, 1)
        feats = phi(ev.poses[steps][:, None], ev.velocities[steps][:, None], (xy, ev.kinds, known), iota,
                    field=self.field, speed=self.speed, view_range=self.view_range)  # (2, S, N, D)
        logp = s.likelihood(feats, s.rationality)
        a = ev.actions[steps].reshape(1, -1, 1, 1).expand(2, len(steps), N, 1)
        return logp.gather(-1, a)[..., 0].to(torch.float64).sum(1).T  # (N, 2)

    def rejuvenate(self, state: dict, W: torch.Tensor, t: int, generator: torch.Generator):
        """One Metropolis-Hastings move per particle on the cell of one noticed latent fruit.

        The proposal draws the cell afresh from its conditional at the step it was noticed
        (``w q``), which is its prior given the notice events, so the acceptance ratio is the
        ratio of the action likelihoods (marginal over the intention). The particle keeps its
        total weight; its split over the intentions becomes that of the new cell.
        """
        if not self.latent:
            return state, W
        cell, times = state["cell"], state["noticed_at"]
        N = cell.shape[0]
        lat = torch.tensor(self.latent)
        movable = times[:, lat] <= t  # (N, L)
        if not bool(movable.any()):
            return state, W
        # pick one movable latent fruit per particle (uniformly among the movable ones)
        u = torch.rand(N, len(self.latent), generator=generator, dtype=torch.float64)
        score = torch.where(movable, u, torch.full_like(u, -1.0))
        pick = lat[score.argmax(1)]
        has = movable.any(1)
        rows = torch.arange(N)
        tau = times[rows, pick].clamp(max=self.evidence.n_steps - 1)
        wq = self.w[tau, pick] * self.q[tau]  # (N, C + 1)
        wq = torch.where(has[:, None], wq, torch.ones_like(wq))
        cdf = torch.cumsum(wq, 1)
        u = torch.rand(N, 1, generator=generator, dtype=torch.float64) * cdf[:, -1:]
        new_c = torch.searchsorted(cdf, u)[:, 0].clamp(max=wq.shape[1] - 1)
        proposal = cell.clone()
        proposal[rows, pick] = torch.where(has, new_c, cell[rows, pick])
        # steps before the picked fruit was noticed do not depend on its cell: the proposal's
        # history is the current one up to there, recomputed from the first notice on
        start = int(tau[has].min())
        prior = torch.log(self.intention_probs)[None]
        cur_lv = state["loglik"]
        both = self.history_loglik(torch.cat([cell, proposal]), torch.cat([times, times]), t, start)
        prop_hist = cur_lv - both[:N] + both[N:]
        cur = torch.logsumexp(cur_lv + prior, 1)
        prop_lv = prop_hist + prior
        prop = torch.logsumexp(prop_lv, 1)
        accept = has & (torch.log(torch.rand(N, generator=generator, dtype=torch.float64)) < prop - cur)
        total = torch.logsumexp(W, 1)
        W_new = torch.where(accept[:, None], total[:, None] + prop_lv - prop[:, None], W)
        state = dict(state)
        state["cell"] = torch.where(accept[:, None], proposal, cell)
        state["loglik"] = torch.where(accept[:, None], prop_hist, cur_lv)
        return state, W_new

    # ------------------------------------------------------------------ summaries
    def summaries(self, state: dict, t: int) -> dict[str, torch.Tensor]:
        """Per-particle quantities the results report after step ``t``: ``known`` (N, F) and, for
        each kind and side outside the observer's area (left, right), the probability that some
        fruit of that kind lies there (N, 2, 2), unplaced fruits by their cell prior given unnoticed."""
        ev = self.evidence
        cell, known = state["cell"], state["known"]
        w = self.w[t + 1]  # (F, C + 1)
        p_side = torch.stack([(w * (self.side_of_cell == sd)).sum(-1) for sd in (0, 1)], -1)  # (F, 2)
        placed_side = torch.stack([(self.side_of_cell[cell] == sd) for sd in (0, 1)], -1).to(torch.float64)
        pf = torch.where(known[..., None], placed_side, p_side)  # (N, F, 2)
        out = torch.zeros(known.shape[:-1] + (2, 2), dtype=torch.float64)
        for k in range(2):
            mask = (ev.kinds == k)
            out[..., k, :] = 1.0 - torch.prod(torch.where(mask[:, None], 1.0 - pf, torch.ones_like(pf)), dim=-2)
        return {"known": known, "kind_side": out}
