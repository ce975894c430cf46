"""A perspective written as a program (:mod:`ppl_publicself.models.nested`: the observer's doubt
whether the actor takes in what it sees) through both engines.

* causality: the posterior rows 0..t of the full episode equal those of the episode cut after
  ``t``, exact enumeration to 1e-12, SIS with the same seed bit for bit (the rule of
  ``tests/inference/test_causal.py``, there with 1e-9 for exact);
* SIS against exact: within three reported standard errors + 0.01 of exact P(apple) at every
  step (the band of ``test_sis_within_tolerance_of_exact_with_the_new_latents_and_edge_rules`` in
  ``tests/inference/test_sis_vs_exact.py``), at particle counts where SIS resamples;
* identities (limits of the story, not tests of its fit): ``p_attend = 1`` and ``p_glance = 1``
  are BToM; ``p_attend = 0`` for PrivateSelf in deterministic mode is the probabilistic mode with
  ``p_detect = p_glance`` and ``q_away = 0`` (the glances the engines expand, summed out); the
  posterior is the mixture of its two regimes weighted by their evidence;
* it changes the answer: on the shipped misleading episode (pi_p), by 0.5.
"""

import numpy as np
import pytest
import torch
from pyro import poutine

from ppl_publicself import inference, models
from ppl_publicself.inference import InferenceError
from ppl_publicself.paper.episodes import SHIPPED, shipped_episode

from _episodes import LIK, seeded_episodes

BELIEFS = ("deterministic", "probabilistic")
FIELDS = ("p_intention", "p_known", "p_kind_side", "ess", "log_evidence", "se", "states", "unresolved", "particles",
          "islands_eff")
ENGINES = {"exact": lambda: inference.Enumeration(draws=20, max_states=300_000),
           "sis": lambda: inference.SIS(exact_states=0, particles=100, seed=3, draws=20, max_particles=200)}


def _cuts(ep, n, seed):
    T = len(ep.actions)
    return sorted(set(int(c) for c in np.random.default_rng(seed).integers(0, T - 1, size=n))) if T > 1 else []


def _causal(ep, spec, engine_name, cuts):
    """The posterior of the episode cut after each ``t`` in ``cuts`` against the full one's rows."""
    make = ENGINES[engine_name]
    try:
        full = inference.infer(ep, spec, make())
    except InferenceError as e:  # exact enumeration too big for this episode: it says so
        assert engine_name == "exact" and "states" in str(e), str(e)
        return 0
    for t in cuts:
        cut = inference.infer(ep.prefix(t + 1), spec, make())
        assert len(cut) == t + 1
        for name in FIELDS:
            a, b = getattr(full, name), getattr(cut, name)
            if a is None:
                assert b is None, name
                continue
            if engine_name == "exact" and a.dtype.kind == "f":
                np.testing.assert_allclose(b, a[: t + 1], rtol=0, atol=1e-12, err_msg=name, equal_nan=True)
            else:
                np.testing.assert_array_equal(b, a[: t + 1], err_msg=name)
        np.testing.assert_array_equal(full.draws["intention"][:, : t + 1], cut.draws["intention"])
    return len(cuts)


@pytest.mark.parametrize("engine_name", list(ENGINES))
@pytest.mark.parametrize("world, n, start, cuts", [("small", 4, 100, 2), ("full", 2, 100, 1),
                                                   pytest.param("full", 10, 200, 2, marks=pytest.mark.slow)])
def test_the_program_is_causal_on_random_episodes(engine_name, world, n, start, cuts):
    checked = 0
    for i, ep in enumerate(seeded_episodes(world, n, start=start)):
        for belief in BELIEFS:
            spec = models.make_nested("btom", belief=belief, likelihood=LIK, p_attend=0.5, p_glance=0.3)
            checked += _causal(ep, spec, engine_name, _cuts(ep, cuts, start + i))
    assert checked > 0


@pytest.mark.parametrize("world, n, start, particles", [("small", 8, 1000, 60), ("full", 2, 0, 200),
                                                        pytest.param("small", 30, 0, 60, marks=pytest.mark.slow),
                                                        pytest.param("full", 8, 0, 400, marks=pytest.mark.slow)])
def test_sis_within_three_errors_and_a_hundredth_of_exact(world, n, start, particles):
    """Probabilistic mode (deterministic mode's few states fit any particle count: SIS is exact)."""
    ratio, worst, resampled, compared = 0.0, 0.0, 0, 0
    for i, ep in enumerate(seeded_episodes(world, n, start=start)):
        spec = models.make_nested("btom", belief="probabilistic", likelihood=LIK, p_attend=0.5, p_glance=0.3)
        try:
            exact = inference.infer(ep, spec, inference.Enumeration(draws=0, max_states=100_000))
        except InferenceError:
            continue
        # exact_states=0 and exact_growth=0: the populations split at once at every effort level, so
        # that the sampler itself is compared (with growth, the small world's states fit exactly)
        approx = inference.infer(ep, spec, inference.SIS(exact_states=0, exact_growth=0, particles=particles, seed=i,
                                                          draws=0, max_particles=4 * particles))
        gap = np.abs(exact.p_apple - approx.p_apple)
        ratio = max(ratio, float((gap / (3 * approx.mc_se + 0.01)).max()))  # <= 1: within the band
        worst = max(worst, float(gap.max()))
        resampled += int(np.any(approx.meta["resampled"]))
        compared += 1
    print(f"{world}: {compared} episodes, largest gap {worst:.4f}, largest gap / (3 errors + 0.01): {ratio:.2f}, "
          f"runs that resampled: {resampled}")
    assert compared >= n // 2 and ratio <= 1.0
    assert resampled > 0, "SIS never resampled: the comparison would be vacuous"


def _same(a, b, atol=1e-12):
    for name in ("p_intention", "p_known", "p_kind_side", "log_evidence"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=atol, err_msg=name)


@pytest.mark.parametrize("limit", [dict(p_attend=1.0, p_glance=0.3), dict(p_attend=0.5, p_glance=1.0)],
                         ids=["always_attentive", "glance_always"])
def test_identity_the_limits_are_btom(limit):
    """Identity check: an actor that always attends, or whose every glance lands, is BToM's."""
    for name in SHIPPED:
        ep = shipped_episode(name)
        _same(inference.infer(ep, models.make_nested("btom", likelihood=LIK, **limit), inference.Enumeration()),
              inference.infer(ep, models.make("btom", likelihood=LIK), inference.Enumeration()))
    ep = seeded_episodes("small", 1, start=1001)[0]  # probabilistic mode: hundreds of states
    _same(inference.infer(ep, models.make_nested("btom", belief="probabilistic", likelihood=LIK, **limit),
                          inference.Enumeration()),
          inference.infer(ep, models.make("btom", belief="probabilistic", likelihood=LIK), inference.Enumeration()))


@pytest.mark.parametrize("belief, away_rule", [("deterministic", "side"), ("probabilistic", "side"),
                                               ("probabilistic", "looked")])
def test_identity_the_distracted_tables_at_glance_one_are_btoms(belief, away_rule):
    """Identity check: ``notice_chance`` repeats the rule of ``forward_tables``."""
    for name in ("blind_pi_p", "misleading_pi_a"):
        spec = models.make_nested("btom", belief=belief, away_rule=away_rule, likelihood=LIK, p_glance=1.0)
        m = spec.condition(shipped_episode(name))
        for mine, base in zip((m.wd, m.logzd, m.wqd), (m.w, m.logz, m.wq)):
            assert torch.equal(mine, base)


def test_identity_glances_summed_out_by_the_engines_are_the_probabilistic_mode():
    """Identity check: a distracted PrivateSelf (the actor's own view; deterministic mode) notices
    a fruit in its cone with chance ``p_glance`` per step, which is the probabilistic mode with
    ``p_detect = p_glance`` and nothing found away: the engines expand the explicit ``glance``
    sites, the base model has none."""
    for name in ("simple_pi_a", "misleading_pi_a"):
        ep = shipped_episode(name)
        nested = inference.infer(ep, models.make_nested("privateself", likelihood=LIK, p_attend=0.0, p_glance=0.3),
                                 inference.Enumeration())
        base = inference.infer(ep, models.make("privateself", belief="probabilistic", likelihood=LIK, p_detect=0.3,
                                               q_away=0.0), inference.Enumeration())
        _same(nested, base, atol=1e-12)


def test_identity_the_posterior_is_the_mixture_of_its_two_regimes():
    """``attentive`` is static: the posterior is BToM's and the distracted regime's, weighted by
    the prior times the evidence of each."""
    ep = shipped_episode("misleading_pi_a")
    run = lambda **kw: inference.infer(ep, models.make_nested("btom", likelihood=LIK, p_glance=0.3, **kw),  # noqa: E731
                                       inference.Enumeration())
    mix, att, dis = run(p_attend=0.3), run(p_attend=1.0), run(p_attend=0.0)
    w_att = 0.3 * np.exp(att.log_evidence)
    w_dis = 0.7 * np.exp(dis.log_evidence)
    want = (w_att[:, None] * att.p_intention + w_dis[:, None] * dis.p_intention) / (w_att + w_dis)[:, None]
    np.testing.assert_allclose(mix.p_intention, want, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.exp(mix.log_evidence), w_att + w_dis, rtol=1e-12)


def test_it_changes_the_answer():
    """On the misleading episode (the actor wants a pear; it heads for an apple it has in view, then
    turns away), BToM is sure of the pear from the turn on; with the doubt the observer learns
    that the actor is distracted (an attentive one would not have turned so) and returns to even
    odds. Measured (pi_meta, p_attend 0.5, p_glance 0.2): largest gap 0.50, at step 24;
    P(attentive) 0.75 at step 8, 0.05 at step 9."""
    ep = shipped_episode("misleading_pi_p")
    btom = inference.infer(ep, models.make("btom"), inference.Enumeration())
    nested = inference.infer(ep, models.make_nested("btom"), inference.Enumeration())
    gap = np.abs(nested.p_apple - btom.p_apple)
    assert gap.max() > 0.4, gap.max()
    p_attentive = 0.5 * np.exp(btom.log_evidence - nested.log_evidence)  # Bayes: BToM is the attentive regime
    assert p_attentive[-1] < 0.01 and p_attentive.max() > 0.7
    # the engines' own posterior mean of the state's ``attentive`` (a summary of the model) is that ratio
    np.testing.assert_allclose(nested.extra["attentive"], p_attentive, rtol=1e-9, atol=1e-12)
    assert "mean_attentive" in nested.to_dataframe().columns


def test_the_program_is_pyro_sites():
    """One step under ``poutine.trace``: the sites of the story, with the particle plate."""
    m = models.make_nested("btom", likelihood=LIK).condition(shipped_episode("misleading_pi_p"))
    t = next(t for t in range(m.n_steps) if any(s.name.startswith("glance_") for s in m.substeps(t)))
    state = {}
    pyro_init = poutine.trace(poutine.enum(lambda: m.init(state, 1), first_available_dim=-2)).get_trace()
    assert "iota" in pyro_init.nodes
    state["iota"] = torch.arange(2).reshape(2, 1)
    state["attentive"] = torch.zeros(1, dtype=torch.long)  # distracted: every glance is a choice
    sites = {}
    for sub in m.substeps(t):  # one trace per piece, as the engines run them
        tr = poutine.trace(sub.fn).get_trace(state)
        sites.update({n: s for n, s in tr.nodes.items() if s["type"] == "sample" and n != "particles"})
    kinds = {name.split("_")[0] for name in sites}
    assert {"glance", "notice", "action"} <= kinds, kinds
    assert sites[f"action_{t}"]["is_observed"]
    assert not any(site["is_observed"] for name, site in sites.items() if name.startswith(("glance", "notice")))
