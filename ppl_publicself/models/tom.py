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
     one while it was out of the observer's sight. With ``away_rule="looked"`` the second
     factor is ``(1 - p_detect) ** n_c`` instead, ``n_c`` the poses the observer imagines for
     the unseen steps (an out-and-back path from the heading it left with and the time away,
     :func:`~ppl_publicself.models.evidence.imagined_away_poses`) whose cone covers ``c``.
4. Each action the subject sees is ``a_t ~ Categorical(likelihood(phi(pose_t, b_t), iota))``,
   observed.

   *Intentionality* (the paper's section 5, off by default): with ``rationality_grid`` the
   likelihood's inverse temperature ``beta`` is a static latent with a prior over the grid; with
   ``epsilon > 0`` each action is goal-directed with probability ``1 - epsilon`` and otherwise
   uniform over the 5 actions (a policy with no intention), independently per step:
   ``P(a_t | b_t, iota, beta) = (1 - epsilon) pi(a_t | phi, iota, beta) + epsilon / 5``. The
   intention and ``beta`` are enumerated together as one static hypothesis ``j = g * 2 + iota``
   (``g`` the grid index), so the engines keep an exact weight per (intention, rationality) in
   every particle (Rao-Blackwellised, as for the intention alone); the per-step
   goal-directedness is summed out inside the action's probability (exact), and its posterior
   share is read off per hypothesis and state (``summaries``).

   *The observer's edges* (``edge_actions``, off by default): the action at which the actor
   leaves the subject's sight enters as ``sum_{a in A_exit} P(a | ...)``, ``A_exit`` the actions
   that take it out of the area from the pose seen (the world's kinematics without contacts);
   the one at which it comes back, at the step it is seen again, as ``sum_{a in A_entry} P(a |
   pose_before(a), ...)``, each action evaluated at the pose it must have started from (a flat
   prior over that unseen pose). Both after the step's notices, so they see the belief the
   actor has then.

   *Situation prior* (``situation_prior``, off by default): ``P(iota)`` leans to the kind of
   the fruit nearest to (or, ``facing_kind``, nearest in the cone of) the actor at spawn, among
   the fruits the subject sees at step 0: ``(1 - w) prior + w onehot(kind)``.

A fruit's cell matters to the actions only once the fruit is known, so the program draws it
*when the fruit is first noticed*, from its exact conditional: one site per fruit and step,
``notice_{t,f} ~ Categorical(1 - pi_{t,f}, w_{t,f}(c_1) q_t(c_1), ..., w_{t,f}(c_K) q_t(c_K))``
(0: not noticed; ``k``: noticed now at cell ``c_k``), with ``pi_{t,f} = sum_c w_{t,f}(c) q_t(c)``
and ``w_{t,f}`` the distribution of the cell given everything the subject has seen before ``t``
and that the fruit went unnoticed so far (``w_{t+1,f}`` proportional to ``w_{t,f} g_{t,f} (1 - q_t)``).
This is the same joint distribution as drawing every cell at the start, written so that engines
never carry cells that no observation touches.

5. The subject's own view at ``t`` (PublicSelf: what the actor sees with its true cone) is
   evidence on the layout, a factor ``view_t = prod_f g_{t,f}(cell_f)`` (``Evidence.view_factor``):
   a fruit the actor sees in the observer's area is there, cells it looks at without a fruit are
   empty. It is read at step ``t`` and not before, so the posterior is a filter.

The program is written as ``init(state, num_particles)`` and the pieces ``substeps(t)`` of each
step (view factor, notice sites, action), with the particles in a plate at dim -1 and the
intention kept enumerated by Pyro (``infer={"enumerate": "parallel"}``) at dim -2. Latent sites
are ordinary ``pyro.sample`` statements that an engine enumerates. This module imports no inference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import pyro
import pyro.distributions as dist
import torch

from .._checks import real
from ..errors import InputError
from ..policies.features import phi
from ..world import geometry
from .evidence import Evidence, get_perspective

__all__ = ["ModelSettings", "TheoryOfMindModel", "Substep", "BELIEF_MODES", "INTENTIONS", "SITUATION_PRIORS",
           "AWAY_RULES"]

BELIEF_MODES = ("deterministic", "probabilistic")
INTENTIONS = ("apple", "pear")
_FAR = -1.0e3  # where a fruit "elsewhere" is put: never in any cone, never read (masked as unknown)


@dataclass(frozen=True)
class ModelSettings:
    """Settings of a theory-of-mind model (everything but the episode), checked when made (also by
    ``dataclasses.replace``): the numbers become plain floats, or an :class:`InputError` is raised."""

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
    """Probabilistic mode, ``away_rule="side"``: chance the actor noticed an unknown fruit on the
    side where it was out of the observer's sight, judged when it comes back into view."""
    name: str = field(default="", compare=False)
    rationality_grid: tuple[float, ...] | None = None
    """The actor's rationality as a latent (the paper's section 5: people "could have suspected
    the intentionality of the actor's behaviour"): a grid of Boltzmann inverse temperatures, one
    of which holds for the whole episode, enumerated exactly jointly with the intention. ``None``
    (the default): a point mass at ``rationality``."""
    rationality_prior: tuple[float, ...] | None = None
    """Prior over ``rationality_grid`` (normalised; ``None``: uniform)."""
    epsilon: float = 0.0
    """Chance that an action is not goal-directed: it then comes from a policy with no intention
    (uniform over the 5 actions), independently at every step. 0 (the default): every action
    serves the intention, as in the paper."""
    situation_prior: str | None = None
    """A prior over the intention from the initial situation, as the subject sees it at step 0:
    ``"nearest_kind"`` (the kind of the fruit nearest to the actor when it spawns) or
    ``"facing_kind"`` (the nearest fruit in the actor's assumed cone then), among the fruits whose
    cell the subject knows at step 0 and only if it sees the actor then. A model of the paper's
    two excluded participants, who "related the actor's spawn points to the actor's intention"
    (section 5). ``None`` (the default): off."""
    situation_weight: float = 0.5
    """Strength of the situation prior: the prior becomes ``(1 - w) prior + w onehot(kind)``."""
    edge_actions: bool = False
    """The observer's edges as evidence: the action at which the actor leaves the subject's
    sight (the actions that take it out of the area from the pose seen, marginalised) and the one
    at which it comes back (the actions that could have brought it in, each from its own
    predecessor pose, marginalised). ``False`` (the default): those actions are dropped, as in
    the paper."""
    away_rule: str = "side"
    """Probabilistic mode, what the actor may have found while unseen, judged when it comes back:
    ``"side"`` (the default: every unknown fruit on the side it was away on, chance ``q_away``) or
    ``"looked"`` (a fruit at a cell outside the area is noticed with chance ``1 - (1 -
    p_detect) ** n``, ``n`` the imagined unseen poses whose assumed cone covers the cell: see
    :func:`~ppl_publicself.models.evidence.imagined_away_poses`)."""

    def __post_init__(self):
        get_perspective(self.perspective)  # or an InputError naming the known ones
        if self.belief not in BELIEF_MODES:
            raise InputError("belief", self.belief, f"use one of {', '.join(BELIEF_MODES)}")
        for name, value in _check_numbers(self.rationality, self.prior, self.p_detect, self.q_away).items():
            object.__setattr__(self, name, value)
        for name, value in _check_extras(self.rationality, self.rationality_grid, self.rationality_prior,
                                         self.epsilon, self.situation_prior, self.situation_weight,
                                         self.edge_actions, self.away_rule).items():
            object.__setattr__(self, name, value)


SITUATION_PRIORS = ("nearest_kind", "facing_kind")
AWAY_RULES = ("side", "looked")


def _check_extras(rationality, grid, grid_prior, epsilon, situation, weight, edges, away) -> dict:
    """The settings of the intentionality latents, the situation prior and the observer's edges,
    checked (grids as tuples of floats), or an :class:`InputError` naming the field."""
    out = {}
    hint = "None, or a non-empty tuple of finite numbers >= 0 (Boltzmann inverse temperatures), e.g. (0.5, 1, 2, 4)"
    if grid is None:
        out["rationality_grid"] = None
        if grid_prior is not None:
            raise InputError("rationality_prior", grid_prior, "give rationality_grid too (a prior over its values), "
                             "or leave rationality_prior None")
        out["rationality_prior"] = None
    else:
        try:
            g = tuple(real("rationality_grid", x, hint, lo=0.0) for x in grid)
        except (TypeError, InputError):
            raise InputError("rationality_grid", grid, hint) from None
        if not g:
            raise InputError("rationality_grid", grid, hint)
        if rationality != 1.0:
            raise InputError("rationality", rationality, "rationality_grid sets the rationality; leave rationality "
                             "at 1 or drop the grid")
        out["rationality_grid"] = g
        if grid_prior is None:
            out["rationality_prior"] = tuple(1.0 / len(g) for _ in g)
        else:
            ph = f"{len(g)} finite numbers >= 0 with a positive sum, one per rationality_grid value (None: uniform)"
            try:
                pr = tuple(real("rationality_prior", x, ph, lo=0.0) for x in grid_prior)
            except (TypeError, InputError):
                raise InputError("rationality_prior", grid_prior, ph) from None
            if len(pr) != len(g) or not 0 < sum(pr) < math.inf:
                raise InputError("rationality_prior", grid_prior, ph)
            out["rationality_prior"] = tuple(x / sum(pr) for x in pr)
    out["epsilon"] = real("epsilon", epsilon, "a probability in [0, 1) (0: every action is goal-directed)",
                          lo=0.0, hi=1.0)
    if out["epsilon"] >= 1.0:
        raise InputError("epsilon", epsilon, "a probability in [0, 1): at 1 no action says anything of the intention")
    if situation is not None and situation not in SITUATION_PRIORS:
        raise InputError("situation_prior", situation, f"None (off) or one of {', '.join(SITUATION_PRIORS)}")
    out["situation_weight"] = real("situation_weight", weight, "a number in [0, 1] (0: no effect)", lo=0.0, hi=1.0)
    if not isinstance(edges, bool):
        raise InputError("edge_actions", edges, "True or False")
    if away not in AWAY_RULES:
        raise InputError("away_rule", away, f"use one of {', '.join(AWAY_RULES)}")
    return out


def _check_numbers(rationality, prior, p_detect, q_away) -> dict:
    """The numeric settings as plain floats (``prior`` a pair), or an :class:`InputError`."""
    out = {"rationality": real("rationality", rationality, "a finite number >= 0 (0: uniform actions, larger: "
                               "greedier)", lo=0.0)}
    hint = "two finite numbers >= 0 (apple, pear) with a positive sum, e.g. (0.5, 0.5)"
    try:
        pr = tuple(real("prior", x, hint, lo=0.0) for x in prior)
    except (TypeError, InputError):
        raise InputError("prior", prior, hint) from None
    if len(pr) != 2 or not 0 < sum(pr) < math.inf:
        raise InputError("prior", prior, hint)
    out["prior"] = pr
    for name, v in (("p_detect", p_detect), ("q_away", q_away)):
        out[name] = real(name, v, "a probability in [0, 1]", lo=0.0, hi=1.0)
    return out


def _check_log_probs(logp, feats, likelihood, t: int, action) -> None:
    """Refuse what a likelihood returned at step ``t`` unless it is a tensor of shape ``(*batch, 5)``
    whose rows have a finite maximum (no NaN, no +inf, not every action impossible); -inf alone
    (an impossible action) is allowed. One reduction per step."""
    want = tuple(feats.shape[:-1]) + (5,)
    if isinstance(logp, torch.Tensor) and tuple(logp.shape) == want and bool(torch.isfinite(logp.amax(-1)).all()):
        return
    if not isinstance(logp, torch.Tensor) or tuple(logp.shape) != want:
        got = f"shape {tuple(logp.shape)}" if isinstance(logp, torch.Tensor) else f"a {type(logp).__name__}"
        what = f"it returned {got} for features of shape {tuple(feats.shape)}, expected {want}"
    else:
        top = logp.amax(-1)
        counts = (("hold NaN", torch.isnan(logp).any(-1).sum()), ("hold +inf", (logp == math.inf).any(-1).sum()),
                  ("are -inf for every action", (top == -math.inf).sum()))
        what = "its log-probabilities are not usable: " + ", ".join(
            f"{int(n)} of {top.numel()} rows {name}" for name, n in counts if int(n))
    raise InputError("likelihood", likelihood,
                     f"at step {t} (actions[{t}] = {int(action)}) {what}; an action likelihood returns "
                     "log-probabilities of shape (..., 5) for features of shape (..., D), each finite or -inf (an "
                     "impossible action), not -inf for all 5 (torch.log_softmax of finite logits is one)")


@dataclass(frozen=True)
class Substep:
    """One piece of the program's step ``t``: a Pyro fragment ``fn(state)`` and, for engines that
    expand it into every value of its choice, how many values each active particle may take
    (``branching``) and which particles have a choice at all (``active(state)``: a bool mask, or
    ``None`` for all of them)."""

    name: str
    fn: Callable[[dict], None]
    branching: int = 1
    active: Callable[[dict], torch.Tensor | None] = lambda state: None


class TheoryOfMindModel:
    """The generative program of :mod:`ppl_publicself.models.tom`, conditioned on one
    :class:`~ppl_publicself.models.evidence.Evidence`.

    Engines call :meth:`init`, then for ``t = 0 .. n_steps - 1`` the pieces of :meth:`substeps`
    in order (:meth:`step` runs them all). Everything the program reads at step ``t`` is row
    ``t`` of the evidence, and every table it precomputes for step ``t`` is built from rows up to
    ``t`` by a forward recursion, so a posterior at ``t`` cannot depend on later steps.
    """

    #: event dims of the state tensors the engines carry per particle
    state_event_dims = {"cell": 1}
    #: the hypothesis's site in :meth:`init` (the intention, with the rationality grid's index)
    hypothesis_site = "iota"
    #: exchangeable fruits are columns of ``state["cell"]``; ``known`` is averaged over a group's
    lumped_key = "cell"
    lumped_summaries = ("known",)

    def __init__(self, settings: ModelSettings, evidence: Evidence):
        self.settings = settings
        self.evidence = ev = evidence
        cfg = ev.config
        self.field = (cfg.cols, cfg.rows)
        self.speed, self.view_range = cfg.speed, cfg.view_range
        C = ev.cells_xy.shape[0]
        f64 = torch.float64
        self.cells_xy = torch.cat([ev.cells_xy, torch.full((1, 2), _FAR, dtype=ev.cells_xy.dtype)], 0)
        # the likelihood reads single-precision features (what pi_meta computes in anyway)
        self.cells_xy32, self.poses32, self.velocities32 = self.cells_xy.float(), ev.poses.float(), ev.velocities.float()
        self.bucket = C  # "not known (yet)": never in any cone, read as unknown
        self.state_radix = C + 1  # state values are cells 0 .. C (engines may pack states into integers)
        self.visible_cell = torch.cat([ev.observer_visible_cell, torch.zeros(1, dtype=torch.bool)])
        self.side_of_cell = torch.cat([ev.side_of_cell, torch.full((1,), -2, dtype=torch.long)])
        F = ev.n_fruits
        lp = torch.tensor(settings.prior, dtype=f64)
        self.base_intention_probs = lp / lp.sum()
        self._cone = self._cone_cells()
        self.situation_kind = self._situation_kind()
        self.intention_probs = self.intention_prior(self.base_intention_probs)
        # the enumerated "intention-like" hypotheses: j = g * 2 + i for rationality g and intention i
        grid = settings.rationality_grid
        self.grid = None if grid is None else torch.tensor(grid, dtype=f64)
        G = 1 if grid is None else len(grid)
        self.n_hypotheses = 2 * G
        self.hypothesis_intention = torch.arange(2 * G) % 2
        self.hypothesis_group = self.hypothesis_intention  # the answer P(intention) reports
        self.name = f"{settings.perspective}/{settings.belief}"
        self.n_steps = ev.n_steps
        self.hypothesis_rationality = torch.arange(2 * G) // 2
        T = ev.n_steps
        prior = torch.cat([ev.cell_prior.to(f64), torch.zeros(F, 1, dtype=f64)], 1)
        tot = prior.sum(-1, keepdim=True)
        w = torch.where(tot > 0, prior / torch.where(tot > 0, tot, torch.ones_like(tot)), prior)
        g = torch.cat([ev.view_factor.to(f64), torch.ones(T, F, 1, dtype=f64)], 2)
        self.log_g = torch.log(g)
        self.view_informative = (g[:, :, :C] != 1.0).flatten(1).any(1)
        self._prior_w, self._g = w, g
        tables = self.forward_tables(settings.p_detect, settings.q_away)
        self.w, self.logz, self.pi, self.wq = tables["w"], tables["logz"], tables["pi"], tables["wq"]
        self._tables: dict = {}  # (t, f) -> the notice distribution, see _notice_table
        self.classes = self._exchangeable_classes()
        self._side_onehot = torch.stack([(self.side_of_cell == sd) for sd in (0, 1)], -1).to(f64)  # (C + 1, 2)
        self._kind_idx = [torch.nonzero(ev.kinds == k).flatten().tolist() for k in range(2)]

    def forward_tables(self, p_detect, q_away) -> dict[str, torch.Tensor]:
        """The forward recursion, per fruit, for hypotheses where the fruit is not known yet:

        * ``w[t]`` (T + 1, F, C + 1): its cell's distribution before step ``t`` (given the subject's
          views before ``t`` and no notice before ``t``);
        * ``logz[t]`` (T, F): log P(the subject's view at ``t`` | not known), the view factor of
          those hypotheses;
        * ``pi[t]`` (T, F): the chance to notice it at ``t`` (0 at unwitnessed steps), and
          ``wq[t]`` (T, F, C + 1) where (unnormalised: ``w`` times ``q_t``, the chance that a fruit
          at a cell is noticed at ``t``).

        Row ``t`` is built from evidence rows up to ``t``. ``p_detect`` and ``q_away`` may be
        tensors (the whole-episode program's ``pyro.param`` or sample sites): the tables are then
        differentiable in them."""
        ev, f64 = self.evidence, torch.float64
        T, F, C1 = ev.n_steps, ev.n_fruits, self.cells_xy.shape[0]
        g, w = self._g, self._prior_w
        ws, logz, pis, wqs = [], [], [], []
        zero = torch.zeros(F, C1, dtype=f64)
        for t in range(T):
            ws.append(w)
            u = w * g[t]
            z = u.sum(-1, keepdim=True)
            logz.append(torch.log(z[:, 0]))
            w = torch.where(z > 0, u / torch.where(z > 0, z, torch.ones_like(z)), w)
            if bool(ev.witnessed[t]):
                if self.settings.belief == "deterministic":
                    q = (self._cone[t] & self.visible_cell).to(f64)
                else:
                    q = self._cone[t].to(f64) * p_detect
                    side = int(ev.reentry_side[t])
                    if side >= 0 and self.settings.away_rule == "looked":
                        # where the actor could have looked while unseen (imagined poses)
                        n = torch.cat([ev.away_looks[t], torch.zeros(1, dtype=f64)])
                        away = 1.0 - (1.0 - p_detect) ** n
                        q = 1.0 - (1.0 - q) * (1.0 - away)
                    elif side >= 0:
                        away = (self.side_of_cell == side).to(f64) * q_away
                        q = 1.0 - (1.0 - q) * (1.0 - away)
                wq = w * q
                wqs.append(wq)
                pis.append(wq.sum(-1).clamp(0.0, 1.0))
                rest = w * (1.0 - q)
                tot = rest.sum(-1, keepdim=True)
                w = torch.where(tot > 0, rest / torch.where(tot > 0, tot, torch.ones_like(tot)), w)
            else:
                wqs.append(zero)
                pis.append(zero[:, 0])
        ws.append(w)
        stack = (lambda xs, shape: torch.stack(xs) if xs else torch.zeros(shape, dtype=f64))
        return {"w": torch.stack(ws), "logz": stack(logz, (0, F)), "pi": stack(pis, (0, F)),
                "wq": stack(wqs, (0, F, C1))}

    def _exchangeable_classes(self) -> torch.Tensor:
        """(T, F) long: ``classes[t, f]`` is the smallest index of the fruits the program treats
        exactly like ``f`` up to step ``t`` (same kind, same prior, same views up to ``t``, so the
        same notice tables; the likelihood's features do not depend on how fruits of one kind are
        numbered). Read from rows up to ``t`` only; classes only split as ``t`` grows."""
        ev = self.evidence
        F, T = ev.n_fruits, ev.n_steps
        out = torch.arange(F).repeat(T, 1)
        for f in range(F):
            for g in range(f):
                if int(out[0, g]) != g or int(ev.kinds[f]) != int(ev.kinds[g]) \
                        or not torch.equal(ev.cell_prior[f], ev.cell_prior[g]):
                    continue
                same = (ev.view_factor[:, f] == ev.view_factor[:, g]).all(-1)  # (T,)
                alike = torch.cumprod(same.to(torch.long), 0).bool()
                out[:, f] = torch.where(alike & (out[:, f] == f), torch.full_like(out[:, f], g), out[:, f])
        return out

    def exchangeable(self, t: int) -> list[tuple[int, ...]]:
        """The groups (of two or more fruits) that are exchangeable at step ``t``: an engine may
        keep each group's cells sorted (a lumping of the state space, exact)."""
        row = self.classes[t].tolist()
        groups: dict[int, list[int]] = {}
        for f, c in enumerate(row):
            groups.setdefault(c, []).append(f)
        return [tuple(g) for g in groups.values() if len(g) > 1]

    def _notice_table(self, t: int, f: int):
        """The values of ``notice_{t,f}`` for a particle where fruit ``f`` is not known: 0 (not
        noticed) or ``k >= 1`` (noticed now, at cell ``support[k - 1]``), and their probabilities."""
        key = (t, f)
        if key not in self._tables:
            wq = self.wq[t, f]
            support = torch.nonzero(wq > 0).flatten()
            probs = torch.cat([(1.0 - self.pi[t, f]).clamp(min=0.0).reshape(1), wq[support]])
            self._tables[key] = (support, probs / probs.sum())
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
        """Sample the intention (enumerated); no fruit is known yet."""
        ev = self.evidence
        state["iota"] = pyro.sample("iota", dist.Categorical(self.hypothesis_probs()),
                                    infer={"enumerate": "parallel"})
        state["cell"] = torch.full((num_particles, ev.n_fruits), self.bucket, dtype=torch.long)

    def substeps(self, t: int) -> list[Substep]:
        """The pieces of step ``t`` in order: the subject's own view (a factor), one notice site
        per fruit that may be noticed, the action if the subject sees it."""
        ev = self.evidence
        out = []
        if bool(self.view_informative[t]):
            out.append(Substep(f"view_{t}", lambda state: self._view(state, t)))
        if bool(ev.witnessed[t]):
            for f in range(ev.n_fruits):
                if float(self.pi[t, f]) > 0.0:
                    support, _ = self._notice_table(t, f)
                    out.append(Substep(f"notice_{t}_{f}", lambda state, f=f: self._notice(state, t, f),
                                       branching=len(support) + 1,
                                       active=lambda state, f=f: state["cell"][..., f] == self.bucket))
        if self.settings.edge_actions and bool(ev.entry_actions[t].any()):
            out.append(Substep(f"entry_{t}", lambda state: self._edge(state, t, "entry")))
        if bool(ev.action_observed[t]):
            out.append(Substep(f"action_{t}", lambda state: self._act(state, t)))
        elif self.has_exit(t):
            out.append(Substep(f"exit_{t}", lambda state: self._edge(state, t, "exit")))
        return out

    def observation(self, t: int) -> tuple[str, int]:
        """The evidence of step ``t`` an engine names when nothing explains it: the action."""
        return f"actions[{t}]", int(self.evidence.actions[t])

    def has_exit(self, t: int) -> bool:
        """Whether the exit action at ``t`` is evidence (``edge_actions`` and the actor leaves then)."""
        return self.settings.edge_actions and bool(self.evidence.exit_actions[t].any())

    def has_entry(self, t: int) -> bool:
        """Whether the entry action (``a_{t-1}``, seen from its end at ``t``) is evidence at ``t``."""
        return self.settings.edge_actions and bool(self.evidence.entry_actions[t].any())

    def step(self, state: dict, t: int) -> None:
        """The whole of step ``t``: :meth:`substeps` run in order."""
        for sub in self.substeps(t):
            sub.fn(state)

    def view_log_factor(self, cell: torch.Tensor, t: int, logz: torch.Tensor | None = None) -> torch.Tensor:
        """log of the subject's own view at ``t`` given the cells ``cell`` (..., F) known before
        ``t`` (fruits not known: their view factor ``logz``)."""
        known = cell != self.bucket
        lg = self.log_g[t].gather(-1, cell.movedim(-1, 0).reshape(cell.shape[-1], -1)).reshape(
            (cell.shape[-1],) + cell.shape[:-1]).movedim(0, -1)
        logz = self.logz if logz is None else logz
        return torch.where(known, lg, logz[t].expand_as(lg)).sum(-1)

    # ------------------------------------------------------------------ hypotheses and priors
    def hypothesis_probs(self) -> torch.Tensor:
        """(K,) the prior of the enumerated hypotheses ``j = g * 2 + i`` (rationality ``g`` of the
        grid, intention ``i``); just the intention's prior (K = 2) without a rationality grid."""
        if self.grid is None:
            return self.intention_probs
        rp = torch.tensor(self.settings.rationality_prior, dtype=torch.float64)
        return (rp[:, None] * self.intention_probs[None, :]).reshape(-1)

    def _situation_kind(self) -> int | None:
        """The kind (0 apple, 1 pear) the situation prior points to, from what the subject sees at
        step 0 only: the actor's pose (if it sees the actor then) and the fruits whose cell it
        knows then (inside the observer's area for an observer; PublicSelf: those the actor sees
        there itself at step 0). ``None`` when off, when the actor is not seen at 0, when no such
        fruit (in the cone, for ``facing_kind``) is known, or when the nearest apple and pear tie."""
        s, ev = self.settings, self.evidence
        if s.situation_prior is None or s.situation_weight == 0.0 or not bool(ev.witnessed[0]):
            return None
        C = ev.cells_xy.shape[0]
        known = {}
        for f in range(ev.n_fruits):
            prior = ev.cell_prior[f] * ev.view_factor[0, f]
            nz = torch.nonzero(prior > 0).flatten()
            if len(nz) == 1 and int(nz[0]) < C and bool(ev.observer_visible_cell[nz[0]]):
                known[f] = int(nz[0])
        if s.situation_prior == "facing_kind":
            known = {f: c for f, c in known.items() if bool(self._cone[0, c])}
        best: dict[int, float] = {}
        for f, c in known.items():
            d = float(torch.linalg.norm(ev.cells_xy[c] - ev.poses[0, :2]))
            k = int(ev.kinds[f])
            best[k] = min(best.get(k, math.inf), d)
        if not best:
            return None
        if len(best) == 2 and abs(best[0] - best[1]) < 1e-9:
            return None
        return min(best, key=best.get)

    def intention_prior(self, prior):
        """The prior over the intentions after the situation prior (``prior`` as given when it is
        off or points nowhere); ``prior`` may be a tensor (a ``pyro.param``)."""
        k = self.situation_kind
        if k is None:
            return prior
        w = self.settings.situation_weight
        one = torch.zeros(2, dtype=torch.float64)
        one[k] = 1.0
        return (1.0 - w) * prior + w * one

    # ------------------------------------------------------------------ the action likelihood
    def _split(self, iota, rationality):
        """The intention and rationality of hypothesis indices ``iota``."""
        if self.grid is None:
            return iota, (self.settings.rationality if rationality is None else rationality)
        iota = torch.as_tensor(iota)
        return iota % 2, iota // 2

    def policy_logits(self, cell: torch.Tensor, iota, t: int, rationality=None, pose=None,
                      velocity=None) -> torch.Tensor:
        """Log-probabilities (..., 5) of the goal-directed policy at ``t`` given the known cells
        ``cell`` (..., F) and the hypothesis ``iota`` (the intention, or with a rationality grid
        ``g * 2 + intention``): the likelihood on ``phi``, at the pose and velocity of step ``t``
        (or ``pose``, ``velocity``: an entry action's predecessor)."""
        ev, s = self.evidence, self.settings
        known = cell != self.bucket
        xy = self.cells_xy32[cell]
        io, rho = self._split(iota, rationality)
        pose = self.poses32[t] if pose is None else pose.float()
        vel = self.velocities32[t] if velocity is None else velocity.float()
        feats = phi(pose, vel, (xy, ev.kinds, known), io, field=self.field, speed=self.speed,
                    view_range=self.view_range)
        if self.grid is None:
            logp = s.likelihood(feats, rho)
            _check_log_probs(logp, feats, s.likelihood, t, ev.actions[t])
            return logp
        K = self.n_hypotheses
        if isinstance(iota, torch.Tensor) and tuple(iota.shape) == (K, 1) and cell.dim() == 2 \
                and torch.equal(iota.flatten(), torch.arange(K)):
            # the engines' layout (every hypothesis against every state): the features of the two
            # intentions once, the likelihood once per rationality, stacked as j = g * 2 + i
            two = phi(pose, vel, (xy, ev.kinds, known), torch.arange(2).reshape(2, 1), field=self.field,
                      speed=self.speed, view_range=self.view_range)
            lgs = []
            for g in range(len(self.grid)):
                lg = s.likelihood(two, float(self.grid[g]))
                _check_log_probs(lg, two, s.likelihood, t, ev.actions[t])
                lgs.append(lg)
            return torch.stack(lgs).reshape((K,) + tuple(lgs[0].shape[1:]))
        out = None
        for g in range(len(self.grid)):
            lg = s.likelihood(feats, float(self.grid[g]))
            _check_log_probs(lg, feats, s.likelihood, t, ev.actions[t])
            out = lg if out is None else torch.where((rho == g)[..., None], lg, out)
        return out

    def action_logits(self, cell: torch.Tensor, iota, t: int, rationality=None, pose=None,
                      velocity=None) -> torch.Tensor:
        """Log-probabilities (..., 5) of the actor's actions at ``t``: the goal-directed policy
        (:meth:`policy_logits`), mixed with the uniform policy with weight ``epsilon``."""
        logp = self.policy_logits(cell, iota, t, rationality, pose, velocity)
        eps = self.settings.epsilon
        if eps == 0.0:
            return logp
        return torch.logaddexp(logp + math.log1p(-eps), torch.full_like(logp, math.log(eps / 5.0)))

    def action_terms(self, cell: torch.Tensor, iota, t: int, rationality=None, kind: str = "action"):
        """``(log P(evidence), log P(evidence, goal-directed))`` (...,) of the step's action evidence:
        ``"action"``, the action at ``t`` (observed); ``"exit"``, that action ``t`` took the actor
        out of the subject's sight (the actions that do so, marginalised); ``"entry"``, that action
        ``t - 1`` brought it in (each consistent action from its own predecessor pose, marginalised,
        a flat prior over that pose)."""
        ev, eps = self.evidence, self.settings.epsilon
        if kind == "entry":
            lps, mask = [], ev.entry_actions[t]
            for a in torch.nonzero(mask).flatten().tolist():
                lp = self.policy_logits(cell, iota, t, rationality, ev.entry_poses[t, a], ev.entry_velocities[t, a])
                lps.append(lp[..., a])
            goal = torch.logsumexp(torch.stack(lps, -1), -1)
            n = int(mask.sum())
        else:
            lp = self.policy_logits(cell, iota, t, rationality)
            if kind == "exit":
                mask = ev.exit_actions[t]
                goal = torch.logsumexp(lp[..., mask], -1)
                n = int(mask.sum())
            else:
                goal = lp[..., int(ev.actions[t])]
                n = 1
        goal = goal.to(torch.float64)
        if eps == 0.0:
            return goal, goal
        goal = goal + math.log1p(-eps)
        return torch.logaddexp(goal, torch.full_like(goal, math.log(eps * n / 5.0))), goal

    def _view(self, state: dict, t: int) -> None:
        """The subject's own view at ``t`` as evidence on the layout (PublicSelf: the actor's view)."""
        cell = state["cell"]
        with pyro.plate("particles", cell.shape[-2], dim=-1):
            pyro.factor(f"view_{t}", self.view_log_factor(cell, t))

    def _notice(self, state: dict, t: int, f: int) -> None:
        """``notice_{t,f}``: 0 = not noticed (or already known), ``k`` = noticed now at ``support[k-1]``."""
        support, probs = self._notice_table(t, f)
        cell = state["cell"]
        known = cell[..., f] != self.bucket
        none = torch.zeros_like(probs)
        none[0] = 1.0
        p = torch.where(known[..., None], none, probs)
        with pyro.plate("particles", cell.shape[-2], dim=-1):
            n = pyro.sample(f"notice_{t}_{f}", dist.Categorical(probs=p, validate_args=False))
        new = torch.where(n == 0, cell[..., f], support[(n - 1).clamp(min=0)])
        cells = list(torch.broadcast_tensors(*[new if g == f else cell[..., g] for g in range(cell.shape[-1])]))
        state["cell"] = torch.stack(cells, -1)

    def _edge(self, state: dict, t: int, kind: str) -> None:
        """The entry or exit action as evidence (a factor): see :meth:`action_terms`."""
        cell = state["cell"]
        total, _ = self.action_terms(cell, state["iota"], t, kind=kind)
        with pyro.plate("particles", cell.shape[-2], dim=-1):
            pyro.factor(f"{kind}_{t}", total)

    def _act(self, state: dict, t: int) -> None:
        """``action_t ~ Categorical(likelihood(phi(pose_t, b_t), iota))``, observed."""
        cell = state["cell"]
        logp = self.action_logits(cell, state["iota"], t)
        with pyro.plate("particles", cell.shape[-2], dim=-1):
            pyro.sample(f"action_{t}", dist.Categorical(logits=logp, validate_args=False), obs=self.evidence.actions[t])

    def strata(self, state: dict) -> torch.Tensor:
        """(N,) long: which fruits each state's belief holds, one bit per fruit. States with the
        same label are the same kind of explanation of the actions (the actor knows these fruits
        and not the others); an engine may keep representatives of every label when it drops
        states, so that an explanation that is unlikely now (the actor has missed a fruit it could
        see) is still there when later actions favour it."""
        known = (state["cell"] != self.bucket).long()
        return (known * (2 ** torch.arange(known.shape[-1]))).sum(-1)

    # ------------------------------------------------------------------ summaries
    def summaries(self, state: dict, t: int) -> dict[str, torch.Tensor]:
        """Per-particle quantities the results report after step ``t``: ``known`` (N, F) and, for
        each kind and side outside the observer's area (left, right), the probability that some
        fruit of that kind lies there (N, 2, 2), fruits not known by their distribution given so far."""
        cell = state["cell"]
        known = cell != self.bucket
        p_side = self.w[t + 1] @ self._side_onehot  # (F, 2): where a fruit not known is, by side
        q = 1.0 - torch.where(known[..., None], self._side_onehot[cell], p_side)  # (N, F, 2): no such fruit there
        out = []
        for idx in self._kind_idx:  # P(some fruit of the kind on the side) = 1 - prod of the fruits' absence
            none = torch.ones_like(q[..., 0, :])
            for f in idx:
                none = none * q[..., f, :]
            out.append(1.0 - none)
        out = torch.stack(out, -2)
        res = {"known": known, "kind_side": out}
        if self.settings.epsilon > 0.0:
            # P(action t goal-directed | hypothesis, state): the prior 1 - epsilon where the subject
            # has no evidence of action t, else the posterior share of the goal-directed policy
            K = self.n_hypotheses
            kind = "action" if bool(self.evidence.action_observed[t]) else ("exit" if self.has_exit(t) else None)
            if kind is None:
                res["goal"] = torch.full((cell.shape[0], K), 1.0 - self.settings.epsilon, dtype=torch.float64)
            else:
                hyp = torch.arange(K).reshape(K, 1)
                total, goal = self.action_terms(cell, hyp, t, kind=kind)
                res["goal"] = torch.exp(goal - total).T  # (N, K)
        return res
