"""Revisit moves (``SIS(revisit=n)``): Metropolis-Hastings moves on the cell of a fruit the belief
holds, from its notice table at the step it was noticed, accepted by the later evidence.

They must leave the filter's target invariant (the weights and evidence estimates as they are,
every cell one the notice step allows), and agree with exact enumeration on seeded episodes
within the sampler's own spread. That they are causal and seeded: ``test_causal.py``."""

import numpy as np
import pytest
import torch

from ppl_publicself import InputError, inference, models
from ppl_publicself.inference import _forward
from ppl_publicself.policies import HeuristicLikelihood

from _episodes import seeded_episodes


def test_revisit_is_checked():
    with pytest.raises(InputError, match="revisit"):
        inference.SIS(revisit=-1).checked()
    with pytest.raises(InputError, match="revisit"):
        inference.SIS(revisit=1.5).checked()


def test_a_move_keeps_the_weights_and_every_cell_within_its_notice_table(monkeypatch):
    """Checked on every move of real runs: the states' weights per island (the evidence
    estimates) are unchanged, every fruit a state knows has a cell of positive probability in its
    notice table at the step it was noticed, and some moves are accepted (else nothing is tested)."""
    calls = {"moves": 0, "changed": 0}
    real = _forward._revisit

    def checked(pts, model, t, replicates, gen, groups):
        out = real(pts, model, t, replicates, gen, groups)
        calls["moves"] += 1
        n_isl = int(pts.island.max()) + 1
        before = torch.zeros(n_isl, dtype=torch.float64).index_add(0, pts.island, torch.exp(_forward._row_lse(pts.W)))
        after = torch.zeros(n_isl, dtype=torch.float64).index_add(0, out.island, torch.exp(_forward._row_lse(out.W)))
        torch.testing.assert_close(after, before, rtol=1e-12, atol=0)
        hyp = out.island // replicates
        since = out.aux.since[torch.arange(len(out)), hyp]
        cell = out.state["cell"]
        known = cell != model.bucket
        assert torch.equal(known, since >= 0)
        r, f = torch.nonzero(known, as_tuple=True)
        assert bool((since[r, f] <= t).all())
        assert bool((model.wq[since[r, f], f, cell[r, f]] > 0).all())
        calls["changed"] += int(len(out) != len(pts) or not torch.equal(
            torch.sort(out.state["cell"], 0).values, torch.sort(pts.state["cell"], 0).values))
        return out

    monkeypatch.setattr(_forward, "_revisit", checked)
    for ep in seeded_episodes("medium", 2, start=0):
        for perspective in ("btom", "publicself"):
            spec = models.make(perspective, belief="probabilistic", likelihood=HeuristicLikelihood(4.0))
            inference.infer(ep, spec, inference.SIS(particles=100, seed=0, draws=0, target_error=None, revisit=2))
    assert calls["moves"] > 10 and calls["changed"] > 0, calls


@pytest.mark.parametrize("extra", [{}, dict(rationality_grid=(0.5, 1.0, 2.0, 4.0), epsilon=0.1, edge_actions=True,
                                            away_rule="looked")], ids=["plain", "grid_epsilon_edges"])
def test_revisit_agrees_with_exact_on_seeded_episodes(extra):
    """On the first medium-world episodes (probabilistic BToM and PublicSelf, the heuristic
    likelihood at beta 4, where 100 particles resample), 16 SIS seeds with revisit moves: at every
    step the seeds' mean lies within 4 of its standard errors + 0.003 of the exact answer, and
    (without the grid, whose error also bounds P(rationality)) at the step of largest error the
    mean reported error is 0.4 to 3 times the root-mean-square error over the seeds. (Measured:
    largest |mean - exact| 0.005 plain and 0.017 with the grid, at most 1.5 of its standard errors;
    ratios 1.0 to 1.6; nearly the same as without moves. A move accepted always, the likelihood
    ignored, fails the first check.)"""
    S, checked = 16, 0
    for ep in seeded_episodes("medium", 3, start=0):
        for perspective in ("btom", "publicself"):
            spec = models.make(perspective, belief="probabilistic", likelihood=HeuristicLikelihood(4.0), **extra)
            exact = inference.infer(ep, spec, inference.Enumeration(draws=0)).p_apple
            runs = [inference.infer(ep, spec, inference.SIS(particles=100, seed=s, draws=0, target_error=None,
                                                             revisit=1)) for s in range(S)]
            p = np.array([r.p_apple for r in runs])
            se = np.array([r.mc_se for r in runs])
            err = p - exact
            band = 4 * err.std(0, ddof=1) / np.sqrt(S) + 0.003
            assert (np.abs(err.mean(0)) <= band).all(), (ep.seed, perspective, np.abs(err.mean(0)).max())
            rmse = np.sqrt((err ** 2).mean(0))
            t = int(np.argmax(rmse))
            if rmse[t] > 1e-3:
                ratio = se[:, t].mean() / rmse[t]
                assert extra or 0.4 < ratio < 3.0, (ep.seed, perspective, ratio)  # with a grid, larger
                checked += 1
    assert checked >= 2, "the test needs episodes where 100 particles are not exact"
