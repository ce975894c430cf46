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

import pyro
import pyro.distributions as dist
import torch

from ._policy import _Policy
from ._tables import _Tables
from .evidence import Evidence
from .settings import ModelSettings
from .steps import Substep

__all__ = ["TheoryOfMindModel", "STEP_ORDER"]

#: the order of the pieces of every step, for the engines' program (:meth:`TheoryOfMindModel.substeps`)
#: and the whole-episode program (:mod:`ppl_publicself.models.program`) alike: the subject's own
#: view, the notices, the action at which the actor comes back into sight, then the action seen
#: (or the one at which it leaves)
STEP_ORDER = ("view", "notice", "entry", "act")

_FAR = -1.0e3  # where a fruit "elsewhere" is put: never in any cone, never read (masked as unknown)


class TheoryOfMindModel(_Tables, _Policy):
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


    # ------------------------------------------------------------------ the program
    def init(self, state: dict, num_particles: int) -> None:
        """Sample the intention (enumerated); no fruit is known yet."""
        ev = self.evidence
        state["iota"] = pyro.sample("iota", dist.Categorical(self.hypothesis_probs()),
                                    infer={"enumerate": "parallel"})
        state["cell"] = torch.full((num_particles, ev.n_fruits), self.bucket, dtype=torch.long)

    def substeps(self, t: int) -> list[Substep]:
        """The pieces of step ``t`` in :data:`STEP_ORDER`: the subject's own view (a factor), one
        notice site per fruit that may be noticed, the entry action, then the action if the subject
        sees it (else the exit action)."""
        pieces = {"view": self._view_pieces, "notice": self._notice_pieces, "entry": self._entry_pieces,
                  "act": self._act_pieces}
        return [sub for kind in STEP_ORDER for sub in pieces[kind](t)]

    def _view_pieces(self, t: int) -> list[Substep]:
        return [Substep(f"view_{t}", lambda state: self._view(state, t))] if bool(self.view_informative[t]) else []

    def _notice_pieces(self, t: int) -> list[Substep]:
        if not bool(self.evidence.witnessed[t]):
            return []
        out = []
        for f in range(self.evidence.n_fruits):
            if float(self.pi[t, f]) > 0.0:
                support, _ = self._notice_table(t, f)
                out.append(Substep(f"notice_{t}_{f}", lambda state, f=f: self._notice(state, t, f),
                                   branching=len(support) + 1,
                                   active=lambda state, f=f: state["cell"][..., f] == self.bucket))
        return out

    def _entry_pieces(self, t: int) -> list[Substep]:
        if self.settings.edge_actions and bool(self.evidence.entry_actions[t].any()):
            return [Substep(f"entry_{t}", lambda state: self._edge(state, t, "entry"))]
        return []

    def _act_pieces(self, t: int) -> list[Substep]:
        if bool(self.evidence.action_observed[t]):
            return [Substep(f"action_{t}", lambda state: self._act(state, t))]
        if self.has_exit(t):
            return [Substep(f"exit_{t}", lambda state: self._edge(state, t, "exit"))]
        return []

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


    # ------------------------------------------------------------------ the action likelihood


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
        if bool(known.any()):
            none = torch.zeros_like(probs)
            none[0] = 1.0
            d = dist.Categorical(probs=torch.where(known[..., None], none, probs), validate_args=False)
        else:
            # the fruit is unknown in every particle (an engine expands those alone): one row,
            # broadcast over the particles by the plate; its log-probabilities are computed here, once
            d = dist.Categorical(probs=probs, validate_args=False)
            d.logits
        with pyro.plate("particles", cell.shape[-2], dim=-1):
            n = pyro.sample(f"notice_{t}_{f}", d)
        new = torch.where(n == 0, cell[..., f], support.index_select(0, (n - 1).clamp(min=0).reshape(-1)).reshape(n.shape))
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
        side = self._side_onehot.index_select(0, cell.reshape(-1)).reshape(cell.shape + (2,))  # = _side_onehot[cell]
        q = 1.0 - torch.where(known[..., None], side, p_side)  # (N, F, 2): no such fruit there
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
