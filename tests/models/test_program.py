"""The whole-episode program (:func:`ppl_publicself.models.program`) under Pyro's own tools:
``poutine.trace``, ``TraceEnum_ELBO``, ``infer_discrete``, ``Predictive``, and gradients.

Anchors: the exact engine's log evidence and posterior (a separate driver of the same story),
a brute-force enumeration of every notice history, and the likelihood's own probabilities.
"""

import itertools
import math
import os
import shutil

import numpy as np
import pyro
import pytest
import torch
from pyro import poutine
from pyro.infer import Predictive, TraceEnum_ELBO, infer_discrete
from scipy import stats

from ppl_publicself import inference, models
from ppl_publicself.errors import InputError
from ppl_publicself.models.program import SETTINGS
from ppl_publicself.paper.episodes import shipped_episode
from ppl_publicself.policies import HeuristicLikelihood

from _episodes import seeded_episodes

PERSPECTIVES = ("privateself", "btom", "publicself")
BELIEFS = ("deterministic", "probabilistic")
H = HeuristicLikelihood(2.0)


def lik64(features, rationality=1.0):
    """The heuristic likelihood in double precision."""
    return H(features.double(), rationality)


def log_evidence(prog) -> float:
    return -TraceEnum_ELBO(max_plate_nesting=getattr(prog, "max_plate_nesting", 0)).loss(prog, lambda: None)


def small(n=4, start=0):
    return seeded_episodes("small", n, start=start)


@pytest.mark.parametrize("belief", BELIEFS)
@pytest.mark.parametrize("perspective", PERSPECTIVES)
def test_enum_elbo_log_evidence_equals_the_exact_engine(perspective, belief):
    """On seeded small-world episodes, to 1e-9 with the single- and the double-precision
    likelihood; and the intention's posterior from conditioning ``iota`` agrees with the
    engine's at the last step."""
    for ep in small(3):
        for lik, tol in ((lik64, 1e-9), (H, 1e-9)):
            spec = models.make(perspective, belief=belief, likelihood=lik)
            exact = inference.infer(ep, spec, inference.Enumeration(draws=0))
            prog = models.program(spec, ep)
            le = log_evidence(prog)
            assert abs(le - exact.log_evidence[-1]) < tol, (ep.seed, le, exact.log_evidence[-1])
        le0 = log_evidence(poutine.condition(prog, {"iota": torch.tensor(0)}))
        assert math.exp(le0 - le) == pytest.approx(exact.p_apple[-1], abs=1e-6)


@pytest.mark.parametrize("belief", BELIEFS)
@pytest.mark.parametrize("perspective", PERSPECTIVES)
def test_trace_has_the_story_sites_on_the_full_world(perspective, belief):
    """``poutine.trace`` runs the program on a shipped full-world episode with ``pi_meta``: one
    intention, a state site per fruit and step, a view factor where the subject's view
    informs, the observed actions at the steps the subject sees; observe=False samples them,
    and ``Predictive`` simulates them (vectorised)."""
    ep = shipped_episode("blind_pi_a")
    spec = models.make(perspective, belief=belief)
    prog = models.program(spec, ep)
    tr = poutine.trace(prog).get_trace()
    ev = spec.condition(ep).evidence
    names = [n for n, s in tr.nodes.items() if s["type"] == "sample"]
    T, F = len(ep), ep.config.n_fruits
    assert names[0] == "iota"
    assert {f"state_{t}_{f}" for t in range(T) for f in range(F)} <= set(names)
    acts = [n for n in names if n.startswith("action_")]
    assert acts == [f"action_{t}" for t in range(T) if ev.action_observed[t]]
    for n in acts:
        assert tr.nodes[n]["is_observed"] and int(tr.nodes[n]["value"]) == ep.actions[int(n.split("_")[1])]
    assert np.isfinite(float(tr.log_prob_sum()))
    sim = poutine.trace(models.program(spec, ep, observe=False)).get_trace()
    assert not any(sim.nodes[n]["is_observed"] for n in acts)
    # Predictive runs on the full world too (no enumeration): 200 vectorised simulations
    pyro.set_rng_seed(0)
    draws = Predictive(models.program(spec, ep, observe=False), num_samples=200, parallel=True,
                       return_sites=acts[:3] + ["iota"])()
    assert all(draws[n].shape == (200,) and int(draws[n].min()) >= 0 and int(draws[n].max()) < 5 for n in acts[:3])
    assert 0 < float((draws["iota"] == 0).double().mean()) < 1


def _all_histories(prog):
    """Every assignment of the program's discrete sites with positive prior probability: the
    intention and, per fruit, "never known" or "known from step t at cell c" (c with positive
    notice probability at t), as tensors of the sites' values (one entry per history)."""
    m = prog.models[0]
    ev = m.evidence
    T, F = ev.n_steps, ev.n_fruits
    per_fruit = []
    for f in range(F):
        opts = [None] + [(t, int(c)) for t in range(T) if ev.witnessed[t]
                         for c in torch.nonzero(m.wq[t, f] > 0).flatten().tolist()]
        per_fruit.append(opts)
    combos = list(itertools.product(range(2), *per_fruit))
    values = {"iota": torch.tensor([c[0] for c in combos])}
    for f in range(F):
        index = {int(c): k for k, c in enumerate(prog.support[0][f])}  # cell -> state value
        for t in range(T):
            col = []
            for c in combos:
                o = c[1 + f]
                col.append(index[m.bucket if o is None or t < o[0] else o[1]])
            values[f"state_{t}_{f}"] = torch.tensor(col)
    return values, len(combos)


def _joint_log_prob(prog, values, n):
    """log p(history, actions) for ``n`` histories at once (the program under a plate)."""
    def batched():
        with pyro.plate("histories", n, dim=-1):
            prog()
    tr = poutine.trace(poutine.condition(batched, values)).get_trace()
    tr.compute_log_prob()
    return sum(s["log_prob"] for s in tr.nodes.values() if s["type"] == "sample")


@pytest.mark.parametrize("belief", BELIEFS)
@pytest.mark.parametrize("perspective", PERSPECTIVES)
def test_infer_discrete_map_history_is_the_most_probable_by_brute_force(perspective, belief):
    """MAP (temperature 0) notice history and intention from ``infer_discrete`` have the
    largest joint probability with the actions among all histories, enumerated by brute force."""
    checked = 0
    for ep in small(6):
        spec = models.make(perspective, belief=belief, likelihood=lik64)
        prog = models.program(spec, ep)
        values, n = _all_histories(prog)
        if n > 60_000:
            continue
        lp = _joint_log_prob(prog, values, n)
        best = float(lp.max())
        map_model = infer_discrete(prog, first_available_dim=-1, temperature=0)
        tr = poutine.trace(map_model).get_trace()
        chosen = {k: tr.nodes[k]["value"].reshape(1) for k in values}
        mine = float(_joint_log_prob(prog, chosen, 1)[0])
        assert mine == pytest.approx(best, abs=1e-9), (ep.seed, mine, best)
        # and brute force agrees with the enumerated log evidence
        assert float(torch.logsumexp(lp, 0)) == pytest.approx(log_evidence(prog), abs=1e-9)
        checked += 1
    assert checked >= 3


@pytest.mark.parametrize("perspective, belief", [
    ("btom", "probabilistic"),
    *[pytest.param(p, b, marks=pytest.mark.slow) for p in PERSPECTIVES for b in BELIEFS
      if (p, b) != ("btom", "probabilistic")]])
def test_infer_discrete_samples_follow_the_posterior(perspective, belief):
    """Sampled histories (temperature 1, 2,000 at once under a plate): the fraction with
    intention apple is within 4 binomial standard errors of the exact P(apple), and every sampled
    notice history has positive probability (BToM probabilistic by default, the rest ``slow``)."""
    pyro.set_rng_seed(0)
    n = 2000
    for ep in small(2):
        spec = models.make(perspective, belief=belief, likelihood=lik64)
        exact = inference.infer(ep, spec, inference.Enumeration(draws=0)).p_apple[-1]
        prog = models.program(spec, ep)

        def batched():
            with pyro.plate("samples", n, dim=-1):
                prog()

        tr = poutine.trace(infer_discrete(batched, first_available_dim=-2, temperature=1)).get_trace()
        values = {k: s["value"].reshape(n) for k, s in tr.nodes.items()
                  if s["type"] == "sample" and not s["is_observed"] and k != "samples"}
        assert set(values) == {"iota"} | {f"state_{t}_{f}" for t in range(len(ep)) for f in range(ep.config.n_fruits)}
        frac = float((values["iota"] == 0).double().mean())
        se = math.sqrt(max(exact * (1 - exact), 1e-4) / n)
        assert abs(frac - exact) < 4 * se, (ep.seed, frac, exact)
        assert torch.isfinite(_joint_log_prob(prog, values, n)).all()


@pytest.mark.parametrize("belief", BELIEFS)
@pytest.mark.parametrize("perspective", PERSPECTIVES)
def test_predictive_action_frequencies_match_the_likelihood(perspective, belief):
    """Actions simulated by ``Predictive`` (10,000 draws, vectorised) at a step: their counts
    against the likelihood's probabilities given each draw's intention and states, chi-square
    at level 0.001. The same counts against uniform probabilities are rejected (the test can
    fail)."""
    pyro.set_rng_seed(1)
    ep = small(1)[0]
    spec = models.make(perspective, belief=belief, likelihood=H)
    prog = models.program(spec, ep, observe=False)
    m = prog.models[0]
    steps = [t for t in range(len(ep)) if m.evidence.action_observed[t]]
    t = steps[len(steps) // 2]
    F = ep.config.n_fruits
    sites = ["iota", f"action_{t}"] + [f"state_{t}_{f}" for f in range(F)]
    draws = Predictive(prog, num_samples=10_000, return_sites=sites, parallel=True)()
    cell = torch.stack([prog.support[0][f][draws[f"state_{t}_{f}"].reshape(-1)] for f in range(F)], -1)
    probs = torch.exp(m.action_logits(cell, draws["iota"].reshape(-1), t)).double()
    counts = torch.bincount(draws[f"action_{t}"].reshape(-1), minlength=5).double()
    expected = probs.sum(0)
    keep = expected > 5
    chi2 = float((((counts - expected) ** 2) / expected)[keep].sum())
    dof = int(keep.sum()) - 1
    assert stats.chi2.sf(chi2, dof) > 1e-3, (counts.tolist(), expected.tolist())
    uniform = torch.full((5,), counts.sum() / 5)
    assert stats.chi2.sf(float(((counts - uniform) ** 2 / uniform).sum()), 4) < 1e-3


@pytest.mark.parametrize("name", ["rationality", "p_detect", "q_away"])
def test_gradients_of_the_log_evidence_match_finite_differences_of_the_exact_engine(name):
    """``TraceEnum_ELBO.differentiable_loss`` with a setting as ``pyro.param``: the gradient of
    the log evidence equals the central difference of the exact engine's (step 1e-5) to 1e-5
    relative."""
    ep = small(3)[2]
    base = {"rationality": 1.3, "p_detect": 0.7, "q_away": 0.4}
    spec = models.make("btom", belief="probabilistic", likelihood=lik64, **base)
    pyro.clear_param_store()
    prog = models.program(spec, ep, **{name: "param"})
    loss = TraceEnum_ELBO(max_plate_nesting=0).differentiable_loss(prog, lambda: None)
    loss.backward()
    grad = -float(pyro.param(name).unconstrained().grad)
    # chain rule through the constraint's transform, at the initial value
    x = pyro.param(name).unconstrained().detach().clone().requires_grad_(True)
    tr = torch.distributions.transform_to(SETTINGS[name])
    tr(x).backward()
    dvalue_dx = float(x.grad)
    h = 1e-5
    ev = [inference.infer(ep, spec.replace(**{name: base[name] + s * h}), inference.Enumeration(draws=0)).log_evidence[-1]
          for s in (1, -1)]
    fd = (ev[0] - ev[1]) / (2 * h)
    assert grad / dvalue_dx == pytest.approx(fd, rel=1e-5, abs=1e-7), (grad / dvalue_dx, fd)
    pyro.clear_param_store()


def test_settings_as_sample_sites_and_several_episodes():
    """A setting may be a sample site (here a fixed-value Delta: the log evidence then equals the
    spec's); several episodes share the settings and their log evidences add."""
    import pyro.distributions as dist

    eps = small(2)
    spec = models.make("publicself", belief="probabilistic", likelihood=lik64, rationality=1.5)
    both = log_evidence(models.program(spec, eps))
    each = sum(log_evidence(models.program(spec, e)) for e in eps)
    assert both == pytest.approx(each, abs=1e-9)
    r = torch.tensor(1.5, dtype=torch.float64)
    as_site = models.program(spec.replace(rationality=1.0), eps[0], rationality=dist.Delta(r))
    guide = (lambda: pyro.sample("rationality", dist.Delta(r)))  # the ELBO is then log p(actions | 1.5)
    elbo = -TraceEnum_ELBO(max_plate_nesting=0).loss(as_site, guide)
    assert elbo == pytest.approx(log_evidence(models.program(spec, eps[0])), abs=1e-9)
    assert poutine.trace(as_site).get_trace().nodes["rationality"]["value"] == r
    tr = poutine.trace(models.program(spec, eps)).get_trace()
    assert "e1/iota" in tr.nodes and "e0/state_0_0" in tr.nodes


def test_bad_program_arguments_are_refused():
    ep = small(1)[0]
    spec = models.make("btom", likelihood=lik64)
    for kwargs, field in ((dict(temperature=1.0), "temperature"), (dict(rationality="learn"), "rationality"),
                          (dict(observe=1.5), "observe"), (dict(rationality=float("nan")), "rationality")):
        with pytest.raises(InputError, match=f"^{field} = "):
            models.program(spec, ep, **kwargs)
    with pytest.raises(InputError, match="^episodes = "):
        models.program(spec, [])


@pytest.mark.parametrize("belief", BELIEFS)
@pytest.mark.parametrize("perspective", PERSPECTIVES)
def test_render_model_shows_the_story_dependencies(perspective, belief):
    """``pyro.render_model`` draws the program (graphviz, a dev dependency) and Pyro's own
    provenance tracking finds the story's edges: the action at t depends on the intention and on
    every fruit's state at t; a fruit's state at t on its state at t - 1 alone."""
    ep = small(1)[0]
    prog = models.program(models.make(perspective, belief=belief, likelihood=H), ep)
    g = pyro.render_model(prog, render_distributions=True)
    assert "iota" in g.source and "state_0_0" in g.source
    rel = pyro.infer.inspect.get_model_relations(prog)["sample_sample"]
    F = ep.config.n_fruits
    steps = [t for t in range(len(ep)) if prog.models[0].evidence.action_observed[t]]
    for t in steps:
        assert set(rel[f"action_{t}"]) == {"iota"} | {f"state_{t}_{f}" for f in range(F)}
    for t in range(1, len(ep)):
        for f in range(F):
            assert rel[f"state_{t}_{f}"] == [f"state_{t - 1}_{f}"]


@pytest.mark.skipif(shutil.which("dot") is None and os.environ.get("CI", "") in ("", "local"),
                    reason="Graphviz's dot is not installed (apt-get install graphviz; .ci/run installs it)")
def test_render_model_writes_a_picture_with_graphvizs_dot(tmp_path):
    """``pyro.render_model(..., filename=...)`` runs Graphviz's ``dot`` binary: the picture of the
    whole-episode program is written (CI installs dot and never skips this)."""
    prog = models.program(models.make("btom", likelihood=H), small(1)[0])
    out = tmp_path / "btom.svg"
    pyro.render_model(prog, filename=str(out), render_distributions=True)
    assert out.stat().st_size > 1000 and b"iota" in out.read_bytes()


@pytest.mark.parametrize("perspective", ["privateself", "btom"])
def test_predict_action_gives_the_exact_engines_evidence_increment(perspective):
    """What the subject expects at step t given what it saw before: five probabilities summing to
    1, and, at steps where its own view adds nothing, the one of the action taken equals the exact
    engine's evidence increment at t (``exp(log_evidence[t] - log_evidence[t - 1])``). PublicSelf
    is not anchored this way: the actor's own view informs at every step it sees, and the
    engine's increment then includes that view."""
    checked = 0
    for ep in small(4):
        spec = models.make(perspective, belief="probabilistic", likelihood=lik64)
        exact = inference.infer(ep, spec, inference.Enumeration(draws=0))
        m = spec.condition(ep)
        steps = [t for t in range(1, len(ep)) if m.evidence.action_observed[t] and not m.view_informative[t]]
        for t in steps[:2]:
            p = models.predict_action(spec, ep, t)
            assert p.shape == (5,) and p.sum() == pytest.approx(1.0, abs=1e-12)
            inc = math.exp(exact.log_evidence[t] - exact.log_evidence[t - 1])
            assert p[ep.actions[t]] == pytest.approx(inc, rel=1e-9)
            checked += 1
    assert checked >= 2
    with pytest.raises(InputError, match="^t = "):
        models.predict_action(spec, ep, len(ep))


def test_predictive_actions_feed_the_arviz_export():
    """Posterior-predictive actions at every step the subject sees (exact next-action rows, -1
    elsewhere): rows sum to 1, draws follow them (chi-square at 0.001 over 4,000 draws at the
    busiest step), the same seed gives the same draws, and the ArviZ export stores them."""
    ep = small(1)[0]
    spec = models.make("btom", belief="probabilistic", likelihood=H)
    probs, draws = models.predictive_actions(spec, ep, num_samples=4000, seed=5)
    seen = spec.condition(ep).evidence.action_observed.numpy()
    assert np.allclose(probs[seen].sum(1), 1.0) and np.isnan(probs[~seen]).all()
    assert (draws[:, ~seen] == -1).all() and (draws[:, seen] >= 0).all()
    t = int(np.flatnonzero(seen)[len(np.flatnonzero(seen)) // 2])
    counts = np.bincount(draws[:, t], minlength=5)
    expected = probs[t] * len(draws)
    keep = expected > 5
    assert stats.chi2.sf((((counts - expected) ** 2) / expected)[keep].sum(), int(keep.sum()) - 1) > 1e-3
    assert np.array_equal(draws, models.predictive_actions(spec, ep, num_samples=4000, seed=5)[1])
    post = inference.infer(ep, spec, inference.Enumeration(draws=0))
    pp = post.to_inference_data(predictive=draws[:100]).posterior_predictive
    assert pp["action"].shape == (1, 100, int(seen.sum()))  # the steps the subject sees
    np.testing.assert_array_equal(pp["action"].values[0], draws[:100, seen])
