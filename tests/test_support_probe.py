"""The support probe's building block: a state's exact weight from a forward pass over its
sub-states alone (``benchmarks/support_probe.py: substate_weights``) is exact enumeration's, on
states chosen by a seeded draw at every step of the shipped episodes' first 6 steps (where exact
enumeration fits in its default 1,000,000 states; PublicSelf on the blind episodes needs more
from step 1 and is left out), not by hand. The cases hold lumped groups of exchangeable fruits
and groups that split (``misleading_pi_a`` and ``misleading_pi_p`` under PublicSelf)."""

from __future__ import annotations

import runpy
from pathlib import Path

import numpy as np
import pytest
import torch

from ppl_publicself import inference, models
from ppl_publicself.inference import _forward
from ppl_publicself.paper.episodes import SHIPPED, shipped_episode

PROBE = runpy.run_path(str(Path(__file__).resolve().parents[1] / "benchmarks" / "support_probe.py"),
                       run_name="probe_under_test")


def _exact_states(ep, spec, monkeypatch):
    """Exact enumeration's states and log-weights at the end of every step (and the model)."""
    seen: dict = {}
    summarise = _forward._summarise

    def capture(model, pts, t, rec, *a, **k):
        seen[t] = (pts.state["cell"], pts.W)
        seen["model"] = model
        return summarise(model, pts, t, rec, *a, **k)

    monkeypatch.setattr(_forward, "_summarise", capture)
    inference.infer(ep, spec, inference.Enumeration(draws=0))
    return seen


CASES = [(n, "btom") for n in SHIPPED] + [(n, "publicself") for n in SHIPPED if not n.startswith("blind")]


@pytest.mark.parametrize("name,perspective", CASES)
def test_substate_weights_are_exact_enumerations(name, perspective, monkeypatch):
    ep = shipped_episode(name).prefix(6)
    spec = models.make(perspective, belief="probabilistic")
    seen = _exact_states(ep, spec, monkeypatch)
    model = seen["model"]
    g = torch.Generator().manual_seed(len(name) * 7 + len(perspective))
    checked = 0
    for t in range(len(ep.actions)):
        cell, W = seen[t]
        pick = torch.randperm(len(cell), generator=g)[:25]
        lw, n_sub = PROBE["substate_weights"](model, cell[pick], t)
        assert n_sub <= len(cell)  # the union of sub-states is part of exact's states
        both = torch.isfinite(W[pick])
        assert torch.equal(torch.isfinite(lw), both)  # the same states of probability zero
        np.testing.assert_allclose(lw[both].numpy(), W[pick][both].numpy(), rtol=0, atol=1e-9)
        checked += len(pick)
    assert checked > 0


def test_a_state_exact_does_not_hold_gets_no_weight(monkeypatch):
    """A target that is not a state of the posterior (a fruit at a cell it cannot be at) comes out
    at -inf, not at some sub-state's weight."""
    ep = shipped_episode("blind_pi_p")
    spec = models.make("btom", belief="probabilistic")
    seen = _exact_states(ep, spec, monkeypatch)
    model = seen["model"]
    t = len(ep.actions) - 1
    cell, _ = seen[t]
    held = {tuple(r) for r in cell.tolist()}
    B = model.bucket
    absent = next(torch.tensor([[c, B, B, B]]) for c in range(B) if (c, B, B, B) not in held)
    lw, _ = PROBE["substate_weights"](model, absent, t)
    assert bool(torch.isinf(lw).all())
