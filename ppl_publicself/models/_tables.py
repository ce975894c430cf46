"""The fruit-field program's precomputed tables: the forward recursion of where a fruit not
known yet is, the notice distributions, the exchangeable fruits and the cone's cells (a part of
:class:`~ppl_publicself.models.tom.TheoryOfMindModel`)."""

from __future__ import annotations


import torch

from ..world import geometry


class _Tables:
    """Tables of :class:`~ppl_publicself.models.tom.TheoryOfMindModel` (a mixin)."""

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
