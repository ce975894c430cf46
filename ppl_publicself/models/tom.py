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

__all__ = ["ModelSettings", "TheoryOfMindModel", "Substep", "BELIEF_MODES", "INTENTIONS"]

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
    """Probabilistic mode: chance the actor noticed an unknown fruit on the side where it was
    out of the observer's sight, judged when it comes back into view."""
    name: str = field(default="", compare=False)

    def __post_init__(self):
        get_perspective(self.perspective)  # or an InputError naming the known ones
        if self.belief not in BELIEF_MODES:
            raise InputError("belief", self.belief, f"use one of {', '.join(BELIEF_MODES)}")
        for name, value in _check_numbers(self.rationality, self.prior, self.p_detect, self.q_away).items():
            object.__setattr__(self, name, value)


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
        self.intention_probs = lp / lp.sum()
        T = ev.n_steps
        prior = torch.cat([ev.cell_prior.to(f64), torch.zeros(F, 1, dtype=f64)], 1)
        tot = prior.sum(-1, keepdim=True)
        w = torch.where(tot > 0, prior / torch.where(tot > 0, tot, torch.ones_like(tot)), prior)
        g = torch.cat([ev.view_factor.to(f64), torch.ones(T, F, 1, dtype=f64)], 2)
        self.log_g = torch.log(g)
        self.view_informative = (g[:, :, :C] != 1.0).flatten(1).any(1)
        self._prior_w, self._g = w, g
        self._cone = self._cone_cells()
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
                    if side >= 0:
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
        state["iota"] = pyro.sample("iota", dist.Categorical(self.intention_probs),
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
        if bool(ev.action_observed[t]):
            out.append(Substep(f"action_{t}", lambda state: self._act(state, t)))
        return out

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

    def action_logits(self, cell: torch.Tensor, iota, t: int, rationality=None) -> torch.Tensor:
        """Log-probabilities (..., 5) of the actor's actions at ``t`` given the known cells
        ``cell`` (..., F) and the intention ``iota``: the likelihood on ``phi``."""
        ev, s = self.evidence, self.settings
        known = cell != self.bucket
        xy = self.cells_xy32[cell]
        feats = phi(self.poses32[t], self.velocities32[t], (xy, ev.kinds, known), iota,
                    field=self.field, speed=self.speed, view_range=self.view_range)
        logp = s.likelihood(feats, s.rationality if rationality is None else rationality)
        _check_log_probs(logp, feats, s.likelihood, t, ev.actions[t])
        return logp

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

    def _act(self, state: dict, t: int) -> None:
        """``action_t ~ Categorical(likelihood(phi(pose_t, b_t), iota))``, observed."""
        cell = state["cell"]
        logp = self.action_logits(cell, state["iota"], t)
        with pyro.plate("particles", cell.shape[-2], dim=-1):
            pyro.sample(f"action_{t}", dist.Categorical(logits=logp, validate_args=False), obs=self.evidence.actions[t])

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
        return {"known": known, "kind_side": out}
