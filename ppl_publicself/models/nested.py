"""A perspective written as a program: *what the observer thinks the actor took in of what it saw*.

BToM (``models.make("btom")``) attributes to the actor every fruit its cone covers. Here the
observer is not sure the actor pays attention: it may be attentive (BToM's actor) or distracted,
and then it takes in each fruit its cone covers only at a glance, with chance ``p_glance`` per
step. The story, one Pyro site per line (the particles in ``pyro.plate("particles", N, dim=-1)``)::

    iota        ~ Categorical(prior)                          # the intention (enumerated at dim -2)
    attentive   ~ Categorical(1 - p_attend, p_attend)         # step 0; static: what kind of looker it is
    for t:
        view_t    factor                                      # the subject's own view of the layout
        for each fruit f not known yet:
            glance_{t,f} ~ Categorical(1 - p_glance, p_glance) if not attentive else 1
            notice_{t,f} ~ BToM's notice of f at t            if glance_{t,f} else 0 (not noticed)
        action_t  ~ Categorical(likelihood(phi(pose_t, belief_t), iota)), observed

The engines expand ``attentive`` and every ``glance`` like any other site; ``attentive`` is kept
in the state, so ``P(attentive)`` is learnt from the actions over the whole episode (an actor that
walks past an apple may want a pear, or may not have taken the apple in). ``glance`` is not kept:
the distracted actor's cell tables (``w``, ``logz``) are BToM's forward recursion with the notice
chance ``p_glance * q_t(c)``, which is the story with every glance summed out, so everything the
results report is exact. Limits: ``p_attend = 1`` or ``p_glance = 1`` is BToM itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import pyro
import pyro.distributions as dist
import torch

from .._checks import real
from .tom import Substep, TheoryOfMindModel

__all__ = ["AttentionModel", "NestedSpec", "make_nested"]
f64 = torch.float64


def _normalise(u, fallback):
    tot = u.sum(-1, keepdim=True)
    return torch.where(tot > 0, u / torch.where(tot > 0, tot, torch.ones_like(tot)), fallback)


class AttentionModel(TheoryOfMindModel):
    """The base perspective's program with the observer's doubt whether the actor attends (see
    the module's story). ``p_attend``: prior P(attentive); ``p_glance``: a distracted actor's
    chance per step of taking in a fruit its cone covers."""

    state_event_dims = {"cell": 1, "attentive": 0, "glance": 0}

    def __init__(self, settings, evidence, p_attend: float = 0.5, p_glance: float = 0.2):
        super().__init__(settings, evidence)
        self.p_attend = real("p_attend", p_attend, "a probability in [0, 1]", lo=0.0, hi=1.0)
        self.p_glance = real("p_glance", p_glance, "a probability in [0, 1]", lo=0.0, hi=1.0)
        self.name = f"{settings.perspective}+attention/{settings.belief}"
        self.wd, self.logzd, self.wqd = self.distracted_tables()

    # ------------------------------------------------------------------ the program
    def init(self, state: dict, num_particles: int) -> None:
        super().init(state, num_particles)  # iota ~ prior; no fruit known
        state["attentive"] = torch.ones(num_particles, dtype=torch.long)  # drawn at step 0
        state["glance"] = torch.ones(num_particles, dtype=torch.long)  # 1 between steps: as if glanced

    def substeps(self, t: int) -> list[Substep]:
        """BToM's pieces of step ``t``, with ``attend`` first at step 0 and each notice gated by a glance."""
        unknown = lambda state, f: state["cell"][..., f] == self.bucket  # noqa: E731
        base = [s for s in super().substeps(t) if not s.name.startswith("notice_")]
        mine = [Substep("attend_0", self._attend, branching=2)] if t == 0 else []
        for f in range(self.evidence.n_fruits):
            if bool(self.evidence.witnessed[t]) and float(self.wq[t, f].sum() + self.wqd[t, f].sum()) > 0:
                mine += [Substep(f"glance_{t}_{f}", lambda s, f=f: self._glance(s, t, f), branching=2,
                                 active=lambda s, f=f: unknown(s, f) & (s["attentive"] == 0)),
                         Substep(f"notice_{t}_{f}", lambda s, f=f: self._notice(s, t, f),
                                 branching=len(self._gated_table(t, f)[0]) + 1,
                                 active=lambda s, f=f: unknown(s, f) & (s["glance"] == 1))]
        k = int(bool(base) and base[0].name == f"view_{t}")
        return base[:k] + mine + base[k:]

    def _attend(self, state: dict) -> None:
        """``attentive ~ Categorical(1 - p_attend, p_attend)``: once, at step 0."""
        with pyro.plate("particles", state["cell"].shape[-2], dim=-1):
            p = torch.tensor([1.0 - self.p_attend, self.p_attend], dtype=f64)
            state["attentive"] = pyro.sample("attentive", dist.Categorical(probs=p))

    def _glance(self, state: dict, t: int, f: int) -> None:
        """``glance_{t,f}``: does the actor take fruit ``f`` in at ``t``? (surely if attentive)."""
        cell, att = state["cell"], state["attentive"]
        doubt, sure = torch.tensor([1.0 - self.p_glance, self.p_glance], dtype=f64), torch.tensor([0.0, 1.0], dtype=f64)
        p = torch.where(((att == 1) | (cell[..., f] != self.bucket))[..., None], sure, doubt)
        with pyro.plate("particles", cell.shape[-2], dim=-1):
            state["glance"] = pyro.sample(f"glance_{t}_{f}", dist.Categorical(probs=p, validate_args=False))

    def _notice(self, state: dict, t: int, f: int) -> None:
        """``notice_{t,f}``: BToM's notice (0 = not noticed, ``k`` = at ``support[k-1]``), after a glance only."""
        support, attentive, distracted = self._gated_table(t, f)
        cell, glance = state["cell"], state["glance"]
        none = torch.zeros_like(attentive)
        none[0] = 1.0
        p = torch.where((state["attentive"] == 1)[..., None], attentive, distracted)
        p = torch.where(((cell[..., f] != self.bucket) | (glance == 0))[..., None], none, p)
        with pyro.plate("particles", cell.shape[-2], dim=-1):
            n = pyro.sample(f"notice_{t}_{f}", dist.Categorical(probs=p, validate_args=False))
        new = torch.where(n == 0, cell[..., f], support[(n - 1).clamp(min=0)])
        cells = torch.broadcast_tensors(*[new if g == f else cell[..., g] for g in range(cell.shape[-1])])
        state["cell"] = torch.stack(cells, -1)
        state["glance"] = torch.ones_like(glance)  # not kept: the glance is summed out of the tables

    def _view(self, state: dict, t: int) -> None:
        """The subject's own view as evidence; a fruit not known has its regime's factor."""
        cell, att = state["cell"], state["attentive"]
        lf = torch.where(att == 1, self.view_log_factor(cell, t), self.view_log_factor(cell, t, self.logzd))
        with pyro.plate("particles", cell.shape[-2], dim=-1):
            pyro.factor(f"view_{t}", lf)

    # ------------------------------------------------------------------ tables
    def notice_chance(self, t: int) -> torch.Tensor:
        """(C + 1,) BToM's ``q_t(c)``, the chance to notice a fruit at cell ``c`` at a witnessed
        step (the rule of :meth:`forward_tables`; a test checks the two agree)."""
        ev, s = self.evidence, self.settings
        if s.belief == "deterministic":
            return (self._cone[t] & self.visible_cell).to(f64)
        q = self._cone[t].to(f64) * s.p_detect
        side = int(ev.reentry_side[t])
        if side < 0:
            return q
        if s.away_rule == "looked":
            away = 1.0 - (1.0 - s.p_detect) ** torch.cat([ev.away_looks[t], torch.zeros(1, dtype=f64)])
        else:
            away = (self.side_of_cell == side).to(f64) * s.q_away
        return 1.0 - (1.0 - q) * (1.0 - away)

    def distracted_tables(self):
        """The distracted actor's ``w`` (T + 1, F, C + 1), ``logz`` (T, F) and ``wq`` (T, F, C + 1):
        :meth:`forward_tables` with the notice chance ``p_glance * q_t`` (``wq``: given a glance)."""
        ev, w = self.evidence, self._prior_w
        ws, logz, wqs = [], [], []
        for t in range(ev.n_steps):
            ws.append(w)
            u = w * self._g[t]
            logz.append(torch.log(u.sum(-1)))
            w = _normalise(u, w)
            if not bool(ev.witnessed[t]):
                wqs.append(torch.zeros_like(w))
                continue
            q = self.notice_chance(t)
            wqs.append(w * q)
            w = _normalise(w * (1.0 - self.p_glance * q), w)
        ws.append(w)
        F, C1 = ev.n_fruits, w.shape[-1]
        stack = lambda xs, shape: torch.stack(xs) if xs else torch.zeros(shape, dtype=f64)  # noqa: E731
        return torch.stack(ws), stack(logz, (0, F)), stack(wqs, (0, F, C1))

    def _gated_table(self, t: int, f: int):
        """The values of ``notice_{t,f}`` after a glance (0, or a cell of ``support``) and their
        probabilities for an attentive and a distracted actor."""
        key = ("gated", t, f)
        if key not in self._tables:
            wq, wqd = self.wq[t, f], self.wqd[t, f]
            support = torch.nonzero((wq + wqd) > 0).flatten()
            rows = [torch.cat([(1.0 - x.sum()).clamp(min=0.0).reshape(1), x[support]]) for x in (wq, wqd)]
            self._tables[key] = (support, *(r / r.sum() for r in rows))
        return self._tables[key]

    # ------------------------------------------------------------------ what the engines read
    def strata(self, state: dict) -> torch.Tensor:
        """BToM's label (which fruits are known) and one more bit: attentive or not."""
        return super().strata(state) + state["attentive"].long() * 2 ** self.evidence.n_fruits

    def summaries(self, state: dict, t: int) -> dict[str, torch.Tensor]:
        """BToM's summaries (a distracted state's fruits not known by its own tables) and ``attentive``."""
        out = super().summaries(state, t)
        cell, att = state["cell"], state["attentive"]
        known = cell != self.bucket
        absent = 1.0 - torch.where(known[..., None], self._side_onehot[cell], (self.wd[t + 1] @ self._side_onehot))
        some = torch.stack([1.0 - absent[..., idx, :].prod(-2) for idx in self._kind_idx], -2)
        out["kind_side"] = torch.where((att == 1)[:, None, None], out["kind_side"], some)
        out["attentive"] = att.to(f64)
        return out


@dataclass(frozen=True)
class NestedSpec:
    """:class:`AttentionModel` before it sees an episode: a base spec (``models.make``) and the doubt."""

    base: object
    p_attend: float = 0.5
    p_glance: float = 0.2

    def __post_init__(self):
        for name in ("p_attend", "p_glance"):
            object.__setattr__(self, name, real(name, getattr(self, name), "a probability in [0, 1]", lo=0.0, hi=1.0))

    perspective = property(lambda self: self.base.perspective)
    belief = property(lambda self: self.base.belief)

    def condition(self, episode) -> AttentionModel:
        model = self.base.condition(episode)  # the base's checks (e.g. pi_meta's trained world)
        return AttentionModel(model.settings, model.evidence, self.p_attend, self.p_glance)


def make_nested(perspective: str = "btom", *, p_attend: float = 0.5, p_glance: float = 0.2, **settings) -> NestedSpec:
    """``models.make(perspective, **settings)`` with the observer's doubt whether the actor takes
    in what it sees (:class:`AttentionModel`); ``inference.infer`` runs it like any spec."""
    from . import make

    return NestedSpec(make(perspective, **settings), p_attend, p_glance)
