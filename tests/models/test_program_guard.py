"""The whole-episode program's size guard: enumerating a program whose joint fruit states would
not fit fails at its first call with an InputError naming the size, instead of exhausting memory."""

import math

import pytest
import torch
from pyro import poutine
from pyro.infer import TraceEnum_ELBO, infer_discrete

from ppl_publicself import models
from ppl_publicself.errors import InputError
from ppl_publicself.models.program import MAX_ELEMENTS
from ppl_publicself.paper.episodes import shipped_episode
from ppl_publicself.policies import HeuristicLikelihood

from _episodes import seeded_episodes

H = HeuristicLikelihood(2.0)


def loss(prog) -> float:
    return TraceEnum_ELBO(max_plate_nesting=0).loss(prog, lambda: None)


def test_the_estimate_follows_the_supports():
    """``H * prod_f S_f * max(5, max_f S_f)``: the joint state of one step, times the larger of
    the action's 5 log-probabilities and one fruit's transition in the broadcast contraction."""
    ep = seeded_episodes("small", 3)[2]
    for spec in (models.make("publicself", likelihood=H), models.make("btom", likelihood=H),
                 models.make("btom", likelihood=H, rationality_grid=(0.5, 1.0, 2.0))):
        prog = models.program(spec, ep)
        S = [len(s) for s in prog.support[0]]
        hyp = 2 * (1 if spec.settings.rationality_grid is None else len(spec.settings.rationality_grid))
        assert prog.enumeration_size == hyp * math.prod(S) * max([5, *S])
    both = models.program(models.make("btom", likelihood=H), seeded_episodes("small", 3))
    assert both.enumeration_size == max(models.program(models.make("btom", likelihood=H), e).enumeration_size
                                        for e in seeded_episodes("small", 3))


def test_a_small_episode_runs_under_the_default_and_is_refused_below_its_estimate():
    ep = seeded_episodes("small", 3)[2]
    spec = models.make("publicself", likelihood=H)
    prog = models.program(spec, ep)
    assert prog.max_elements == MAX_ELEMENTS and prog.enumeration_size < MAX_ELEMENTS
    assert math.isfinite(loss(prog))
    n = prog.enumeration_size
    assert math.isfinite(loss(models.program(spec, ep, max_elements=n)))  # the bound itself is allowed
    tight = models.program(spec, ep, max_elements=n - 1)
    with pytest.raises(InputError) as err:
        loss(tight)
    assert err.value.field == "max_elements" and f"{n:.3g} elements" in str(err.value)
    with pytest.raises(InputError, match="max_elements"):
        infer_discrete(tight, first_available_dim=-1)()  # Pyro's other enumerating tool
    poutine.trace(tight).get_trace()  # one value per site: no enumeration, no bound
    assert math.isfinite(loss(models.program(spec, ep, max_elements=None)))


def test_the_full_world_program_fails_fast_naming_the_size_and_the_fix():
    """The README's whole-episode snippet on a full-world PublicSelf episode (four fruits of 175
    states: about 3e11 elements, terabytes) stops at the first call, before allocating."""
    ep = shipped_episode("simple_pi_a")
    prog = models.program(models.make("publicself"), ep)
    assert prog.enumeration_size > 1e11
    with pytest.raises(InputError) as err:
        loss(prog)
    msg = str(err.value)
    assert err.value.original().field == "max_elements"
    assert "GB" in msg and f"{prog.enumeration_size:.3g} elements" in msg
    assert "inference.SIS" in msg and "inference.Enumeration" in msg and "max_elements=" in msg
    tr = poutine.trace(prog).get_trace()  # tracing (and Predictive) stays cheap and unguarded
    assert "iota" in tr.nodes


def test_bad_limits_are_refused():
    ep = seeded_episodes("small", 1)[0]
    spec = models.make("btom", likelihood=H)
    for bad in (0, -5, "big", float("nan"), float("inf"), torch.tensor([1.0, 2.0])):
        with pytest.raises(InputError, match="^max_elements = "):
            models.program(spec, ep, max_elements=bad)
