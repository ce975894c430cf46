"""Utterance interpretation: exact values of the speaker and the listener worked out by hand, the
figure-1 case, invariances, causality in time, and refused input."""

from fractions import Fraction as F
from itertools import permutations

import numpy as np
import pytest

from ppl_publicself import InputError, models, pragmatics
from ppl_publicself.paper.episodes import shipped_episode
from ppl_publicself.paper.figure1 import FIGURE1_REFERENTS, FIGURE1_STEP, FIGURE1_UTTERANCE, walk_away
from ppl_publicself.pragmatics import Referent, Utterance, listen
from ppl_publicself.pragmatics.meanings import alternatives
from ppl_publicself.pragmatics.rsa import speaker, usefulness
from ppl_publicself.world import replay

A, P = Referent("apple"), Referent("pear")


def close(x, y, tol=1e-12):
    return abs(float(x) - float(y)) <= tol


# ---------------------------------------------------------------- literal meanings, alternatives
def test_literal_tables_as_documented():
    refs = (A, P)
    assert Utterance("this", refs).literal() == (True, True, False)
    assert Utterance("this", refs, (0,)).literal() == (True, False, False)
    assert Utterance("other", refs).literal() == (False, True, False)
    assert Utterance("not-that", refs).literal() == (False, True, True)
    assert Utterance("silence", refs).literal() == (True, True, True)
    assert Utterance("not-that", (A,)).literal() == (False, True)


def test_alternatives():
    this = alternatives(Utterance("this", (A, P)))
    assert [u.key for u in this] == ["this", "this", "this", "silence"]  # {A}, {P}, {A, P}, silence
    neg = alternatives(Utterance("other", (A, P)))
    assert [u.key for u in neg] == ["this", "this", "this", "other", "not-that", "silence"]
    assert Utterance("this", (A, P)) in this and Utterance("not-that", (A, P)) in neg
    assert len(alternatives(Utterance("this", (A,) * 4))) == 2**4 - 1 + 1


# ---------------------------------------------------------------- one test per utterance, by hand
@pytest.mark.parametrize("p_pear", [0.0, 0.3, 0.93, 1.0])
@pytest.mark.parametrize("noise", [0.0, 0.05, 0.5])
def test_you_can_get_this_reads_the_attributed_intention(p_pear, noise):
    """Apple and pear shown: the alternatives are symmetric in apple and pear, so the speaker's
    choice says nothing about the attribution and the interpretation is iota2 itself (trust) or
    its mirror image (distrust)."""
    u = Utterance("this", (A, P))
    tr = listen(u, 1 - p_pear, 0.0, "trust", noise=noise)
    di = listen(u, 1 - p_pear, 0.0, "distrust", noise=noise)
    assert close(tr.p("pear (held)"), p_pear) and close(tr.p("apple (held)"), 1 - p_pear) and tr.p("none") == 0
    assert close(di.p("pear (held)"), 1 - p_pear) and close(di.p("apple (held)"), p_pear)
    assert close(tr.p_attributed[1], p_pear) and close(di.p_attributed[1], p_pear)
    # the actor wants a pear (iota0 = P(apple) 0): trust helps with a pear with P = p_pear
    assert close(tr.p_agree, p_pear) and tr.act == (p_pear > 0.5)
    assert close(di.p_agree, 1 - p_pear) and di.act == (p_pear < 0.5)


def test_you_can_get_this_hand_values_of_the_speaker():
    """U and S1 of the four alternatives of "you can get this" (apple, pear), by hand:
    M = (apple, pear, none); V_trust(., apple) = (1, 0, 1/2)."""
    u = Utterance("this", (A, P))
    alts = alternatives(u)
    got = [usefulness(a, "apple", "trust") for a in alts]
    assert got == [1.0, 0.0, 0.5, 0.5]  # this{apple}, this{pear}, this{apple, pear}, silence (1 + 0 + 1/2) / 3
    assert close(speaker(u, "apple", "trust", noise=0.0), F(1, 2) / F(2))  # 0.5 / (1 + 0 + 0.5 + 0.5)
    assert close(speaker(u, "apple", "trust", noise=0.2), 0.8 * 0.25 + 0.2 / 4)


def test_no_the_other_one_by_hand():
    """"No, the other one" with that one = the apple and the pear: its literal meaning is the pear
    alone. Trust: U(other | apple) = 0, so only a speaker attributing a pear says it; distrust:
    only one attributing an apple (it steers the actor off apples). Hand values of S1:
    alternatives this{A}, this{P}, this{A,P}, other, not-that, silence; U(. | pear, trust) =
    0, 1, 1/2, 1, 3/4, 1/2 (sum 15/4), so S1(other | pear) = 4/15."""
    u = Utterance("other", (A, P))
    assert close(speaker(u, "pear", "trust", 0.0), F(4, 15)) and speaker(u, "apple", "trust", 0.0) == 0
    assert close(speaker(u, "apple", "distrust", 0.0), F(4, 15)) and speaker(u, "pear", "distrust", 0.0) == 0
    for p_apple in (0.2, 0.5, 0.9):
        tr = listen(u, p_apple, 0.0, "trust", noise=0.0)
        di = listen(u, p_apple, 0.0, "distrust", noise=0.0)
        assert tr.p_interpretation == (0.0, 1.0, 0.0) and di.p_interpretation == (0.0, 1.0, 0.0)
        assert tr.p_attributed == (0.0, 1.0) and di.p_attributed == (1.0, 0.0)
        assert tr.p_helping == (0.0, 1.0) and di.p_helping == (0.0, 1.0)  # either way: towards a pear
        assert tr.act and di.act  # the actor wants a pear (iota0 = P(apple) 0)
        assert not listen(u, p_apple, 1.0, "trust", noise=0.0).act  # ... an apple: neither
    # with noise: P(pear | u, trust) = w_p / (w_a + w_p), w_a = 1/2 * eps / 6, w_p = 1/2 ((1 - eps) 4/15 + eps / 6)
    eps = 0.05
    wa, wp = 0.5 * eps / 6, 0.5 * ((1 - eps) * 4 / 15 + eps / 6)
    assert close(listen(u, 0.5, 0.0, "trust", noise=eps).p_attributed[1], wp / (wa + wp))


def test_not_that_one_by_hand():
    """"Not that one" with that one = the apple, the pear in view: literal (pear, none).
    Trust: S1(not | apple) = (1/4) / (9/4) = 1/9, S1(not | pear) = (3/4) / (15/4) = 1/5; the
    speaker attributing an apple means none (1), one attributing a pear the pear (2/3) or none
    (1/3). With iota2 = (1/2, 1/2): P(apple | u) = 5/14, P(pear (in view)) = 9/14 * 2/3 = 3/7,
    P(none) = 4/7. Distrust mirrors it: S1(not | apple) = 1/5, S1(not | pear) = 1/9."""
    u = Utterance("not-that", (A, P))
    assert close(speaker(u, "apple", "trust", 0.0), F(1, 9)) and close(speaker(u, "pear", "trust", 0.0), F(1, 5))
    assert close(speaker(u, "apple", "distrust", 0.0), F(1, 5)) and close(speaker(u, "pear", "distrust", 0.0), F(1, 9))
    tr = listen(u, 0.5, 0.0, "trust", noise=0.0)
    assert close(tr.p_attributed[0], F(5, 14)) and close(tr.p("pear (held)"), F(3, 7))
    assert close(tr.p("none"), F(4, 7)) and tr.p("apple (held)") == 0
    assert close(tr.p_helping[1], F(9, 14)) and tr.act
    di = listen(u, 0.5, 0.0, "distrust", noise=0.0)
    assert close(di.p_attributed[0], F(9, 14)) and close(di.p("pear (held)"), F(3, 7)) and close(di.p("none"), F(4, 7))
    assert close(di.p_helping[1], F(9, 14)) and di.act  # the hostile speaker steers off the apple it attributes
    # "not that one" with nothing else in view means "take none"
    lone = listen(Utterance("not-that", (A,)), 0.5, 0.0, "trust", noise=0.0)
    assert lone.p_interpretation == (0.0, 1.0) and lone.best == "none"


def test_unexplained_utterance_is_not_acted_on():
    """Without noise, "no, the other one" towards the pear is useless to a hostile speaker who
    is sure the actor wants a pear: the reading says so and keeps iota2."""
    r = listen(Utterance("other", (A, P)), 0.0, 0.0, "distrust", noise=0.0)
    assert not r.explained and r.p_utterance == 0 and r.p_attributed == (0.0, 1.0) and not r.act


# ---------------------------------------------------------------- invariances
def _swap(r: Referent) -> Referent:
    return Referent("pear" if r.kind == "apple" else "apple", r.fruit)


@pytest.mark.parametrize("key", ["this", "other", "not-that"])
def test_apple_pear_swap(key):
    rng = np.random.default_rng(0)
    for _ in range(20):
        refs = tuple(Referent(str(rng.choice(["apple", "pear"])), i) for i in range(int(rng.integers(2, 5))))
        p2, p0, eps = rng.random(), rng.random(), float(rng.choice([0.0, 0.05]))
        for stance in ("trust", "distrust"):
            r = listen(Utterance(key, refs), p2, p0, stance, noise=eps)
            s = listen(Utterance(key, tuple(map(_swap, refs))), 1 - p2, 1 - p0, stance, noise=eps)
            assert np.allclose(r.p_interpretation, s.p_interpretation, atol=1e-12)
            assert np.allclose(r.p_attributed, s.p_attributed[::-1], atol=1e-12)
            assert close(r.p_agree, s.p_agree) and r.act == s.act


def test_order_of_shown_objects_does_not_matter():
    refs = (Referent("apple", 0), Referent("pear", 1), Referent("pear", 2))
    base = listen(Utterance("this", refs), 0.3, 0.5, "trust", noise=0.05)
    for perm in permutations(range(3)):
        r = listen(Utterance("this", tuple(refs[i] for i in perm)), 0.3, 0.5, "trust", noise=0.05)
        assert np.allclose([r.p(refs[i].label) for i in range(3)], [base.p(refs[i].label) for i in range(3)])


def test_full_noise_leaves_the_attribution_alone():
    for key, refs in (("other", (A, P)), ("not-that", (A, P, P))):
        r = listen(Utterance(key, refs), 0.3, 0.5, "trust", noise=1.0)
        assert np.allclose(r.p_attributed, (0.3, 0.7))


# ---------------------------------------------------------------- the figure-1 case, on the episode
def test_figure1_pear_under_trust_apple_under_distrust():
    res = pragmatics.interpret(walk_away(), FIGURE1_STEP, FIGURE1_UTTERANCE, list(FIGURE1_REFERENTS))
    assert res.iota2[1] > 0.9
    assert res.trust.p("pear (held)") > 0.9 and res.trust.best == "pear (held)"
    assert res.distrust.p("pear (held)") < 0.1 and res.distrust.best == "apple (held)"
    assert res.iota0 == (0.0, 1.0) and res.trust.act and not res.distrust.act
    assert "act on it" in res.report()


def test_figure1_mistaken_reading_is_discounted():
    """The same behaviour from an actor that wants an apple: the colleague's reading is wrong,
    and the advice under trust is not acted on."""
    res = pragmatics.interpret(walk_away(target="apple"), FIGURE1_STEP, FIGURE1_UTTERANCE, ["apple", "pear"])
    assert res.trust.p("pear (held)") > 0.9 and not res.trust.act
    assert res.distrust.act  # the hostile speaker aims at the pear it attributes: its steering helps the apple
    given = pragmatics.interpret(walk_away(), FIGURE1_STEP, "this", ["apple", "pear"], iota0=1.0)
    assert not given.trust.act and given.iota0_source == "given"


@pytest.mark.parametrize("p_apple", np.linspace(0, 1, 11))
def test_act_only_when_iota2_and_iota0_agree(p_apple):
    """Under trust the speaker helps with iota2: act exactly when iota0 agrees more likely than not."""
    u = Utterance("this", (A, P))
    r = listen(u, 0.04, p_apple, "trust")
    assert close(r.p_agree, 0.04 * p_apple + 0.96 * (1 - p_apple)) and r.act == (r.p_agree > 0.5)


def test_a_tie_is_not_acted_on():
    """Even attribution, even own intention: P(agree) is 0.5 up to rounding and decides nothing."""
    for p2, p0 in ((0.5, 0.5), (0.5, 0.985), (0.5, 0.1 + 0.2)):
        for stance in ("trust", "distrust"):
            r = listen(Utterance("this", (A, P)), p2, p0, stance)
            assert abs(r.p_agree - 0.5) < 1e-12 and not r.act


def test_privateself_iota0_on_a_misleading_episode():
    ep = shipped_episode("misleading_pi_a")
    res = pragmatics.interpret(ep, 7, "you can get this", [0, 2], iota0="privateself")
    assert res.iota0_source == "PrivateSelf" and res.iota0[0] > 0.9 and res.iota2[1] > 0.6
    assert res.trust.best == "fruit 2 (pear)" and not res.trust.act
    assert res.to_dict()["trust"]["p_interpretation"]["fruit 2 (pear)"] == res.trust.p("fruit 2 (pear)")


# ---------------------------------------------------------------- causality in time
@pytest.mark.parametrize("t", [0, 5, 7, 10])
def test_nothing_after_step_t_is_used(t):
    ep = shipped_episode("misleading_pi_a")
    other_future = replay(ep.scenario, ep.actions[:t + 1] + [4, 2, 2, 1], ep.config, target=ep.target)
    for words, refs in (("this", [0, 2]), ("other", [2, 0, 1]), ("not-that", [0, 2])):
        full = pragmatics.interpret(ep, t, words, refs, iota0="privateself").to_dict()
        cut = pragmatics.interpret(ep.prefix(t + 1), t, words, refs, iota0="privateself").to_dict()
        alt = pragmatics.interpret(other_future, t, words, refs, iota0="privateself").to_dict()
        for d in (full, cut, alt):
            d.pop("meta")
        assert full == cut == alt


def test_the_interpretation_moves_with_t():
    """A sanity check that the causality test can fail: the reading does change over time."""
    ep = shipped_episode("misleading_pi_a")
    a = pragmatics.interpret(ep, 5, "this", [0, 2]).trust.p("fruit 2 (pear)")
    b = pragmatics.interpret(ep, 11, "this", [0, 2]).trust.p("fruit 2 (pear)")
    assert abs(a - b) > 0.2


# ---------------------------------------------------------------- refused input
@pytest.fixture(scope="module")
def fig1():
    return walk_away()


@pytest.mark.parametrize("kwargs, field, words", [
    (dict(words="you can have it"), "utterance", ["you can get this", "not that one"]),
    (dict(words=3), "utterance", ["other"]),
    (dict(referents=None), "referents", ["needs 1 referent", "--referents apple pear"]),
    (dict(referents=[]), "referents", ["needs 1 referent"]),
    (dict(referents="apple"), "referents", ["apple or pear"]),
    (dict(words="other", referents=["apple"]), "referents", ["needs 2 referent", "that one"]),
    (dict(referents=["apple", "banana"]), "referents[1]", ["apple or pear", "fruit index"]),
    (dict(referents=["apple", 7]), "referents[1]", ["off the scenario's fruits", "0..3"]),
    (dict(referents=["fruit:-1"]), "referents[0]", ["off the scenario's fruits"]),
    (dict(referents=[True]), "referents[0]", ["apple or pear"]),
    (dict(referents=[2]), "referents[0]", ["does not see fruit 2", "use a fruit it sees (0)"]),
    (dict(referents=[0, "fruit:0"]), "referents[1]", ["named twice"]),
    (dict(referents=["apple"] * 9), "referents", ["at most 8"]),
    (dict(referents=[Referent("pear", 0)]), "referents[0].kind", ["fruit 0 is 'apple'"]),
    (dict(step=13), "step", ["0..12"]),
    (dict(step=-1), "step", ["0..12"]),
    (dict(step=2.0), "step", ["whole number"]),
    (dict(step=True), "step", ["whole number"]),
    (dict(iota0="self"), "iota0", ["target or privateself"]),
    (dict(iota0=1.5), "iota0", ["[0, 1]"]),
    (dict(iota0=(0.5, 0.6)), "iota0", ["summing to 1"]),
    (dict(noise=-0.1), "noise", ["[0, 1]"]),
    (dict(threshold=float("nan")), "threshold", ["[0, 1]"]),
])
def test_bad_input_names_field_value_and_fix(fig1, kwargs, field, words):
    args = dict(episode=fig1, step=8, words="this", referents=["apple", "pear"])
    args.update(kwargs)
    with pytest.raises(InputError) as e:
        pragmatics.interpret(**args)
    assert e.value.field == field
    assert repr(e.value.value) in str(e.value) or e.value.value is None
    for w in words:
        assert w in e.value.hint, (w, e.value.hint)


def test_bad_episode_and_model(fig1):
    with pytest.raises(InputError) as e:
        pragmatics.interpret({"actions": []}, 0, "this", ["apple"])
    assert e.value.field == "episode" and "Episode" in e.value.hint
    with pytest.raises(InputError) as e:
        pragmatics.interpret(fig1, 3, "this", ["apple"], model=models.make("publicself").condition(fig1))
    assert e.value.field == "model" and "after `step`" in e.value.hint
    with pytest.raises(InputError) as e:
        listen(Utterance("this", (A,)), 0.5, 0.5, "neutral")
    assert e.value.field == "stance"
