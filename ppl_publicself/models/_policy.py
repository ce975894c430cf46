"""The fruit-field program's hypotheses, their prior and the action's probability under each (a
part of :class:`~ppl_publicself.models.tom.TheoryOfMindModel`)."""

from __future__ import annotations

import math

import torch

from ..errors import InputError
from ..policies.features import phi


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


class _Policy:
    """Hypotheses and action likelihood of :class:`~ppl_publicself.models.tom.TheoryOfMindModel` (a mixin)."""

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
        xy = self.cells_xy32.index_select(0, cell.reshape(-1)).reshape(cell.shape + (2,))  # = cells_xy32[cell]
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
