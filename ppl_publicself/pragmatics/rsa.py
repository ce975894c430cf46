"""A one-level pragmatic speaker and the listener that inverts it, under trust and under distrust.

The paper's section 2.1: the observer speaks on the intention it attributes to the actor, and the
actor interprets the utterance through ``iota2``, the intention it infers the observer
attributes to it, assuming that the observer intends to help it achieve ``iota2`` (trust,
formula 5: ``INTEND observer (DONE actor iota2)``) or to obstruct it (distrust, formula 6:
``INTEND observer (DONE actor not iota2)``). Section 2.2: comparing ``iota2`` with ``iota0``, the
actor's own intention, tells whether the speaker acts on a correct or a mistaken reading of the
actor, and so whether to act on what it says.

The model, exactly (every sum is over a handful of terms; see :mod:`.meanings` for ``M``,
``[[u]]`` and the alternatives ``A(u)``):

* *Literal listener*: ``L0(m | u) = 1 / |[[u]]|`` for ``m`` in ``[[u]]``, else 0.
* *Value of an object* ``m`` for an attributed intention ``i`` (apple or pear), the world's rewards
  for touching a fruit of kind ``i`` (+1.5), none (about 0) and the other kind (-1.5) mapped onto
  [0, 1]; distrust values what hinders ``i``, ``V = 1 - V_trust``:

  ================ ============= ================
  ``m``            trust ``V``   distrust ``V``
  ================ ============= ================
  of kind ``i``    1             0
  none             1/2           1/2
  the other kind   0             1
  ================ ============= ================

* *Usefulness of an utterance* to the speaker: how much its literal meaning helps (trust) or
  hinders (distrust) the attributed intention, ``U(u | i) = sum_m L0(m | u) V(m | i)``.
* *Speaker* (chooses utterances in proportion to their usefulness):
  ``S1(u | i) = (1 - noise) U(u | i) / sum_{u' in A(u)} U(u' | i) + noise / |A(u)|``
  (``noise`` is :data:`DEFAULT_NOISE`, 0.05, unless given; the first term is uniform over ``A(u)``
  where no alternative has any use, which the value of none, 1/2, rules out). Having chosen ``u``, the speaker means
  an object of ``[[u]]`` of use to it: ``P(m | u, i) = L0(m | u) V(m | i) / U(u | i)``
  (``L0(m | u)`` where ``U(u | i) = 0``).
* *Pragmatic listener* (the actor), with ``iota2`` as its prior over the attributed intention:
  ``P(i | u) = iota2(i) S1(u | i) / P(u)``, ``P(u) = sum_i iota2(i) S1(u | i)``, and the
  interpretation ``P(m | u) = sum_i P(i | u) P(m | u, i)``. Where the stance cannot explain
  ``u`` at all (``P(u) = 0``; only with ``noise = 0``) the reading says so (``explained`` is
  false), keeps ``iota2`` as ``P(i | u)`` and is never acted on.
* *Decision* (section 2.2): the speaker helps with ``i`` (trust) or with the other intention
  (distrust); the actor acts on the utterance when what the speaker helps with agrees with its
  own intention: ``P(agree) = sum_i P(i | u) iota0(helped(i))`` above ``threshold`` (0.5 by
  default: more likely than not; a tie within :data:`TIE` is not acted on). ``iota0`` and the attribution are taken as independent (the
  actor's belief about its own intention and about the observer's reading of it). Under
  distrust "act on it" means that the hostile speaker's steering is aimed at the intention the
  actor does not have (a mistaken reading), so that following it serves the actor.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from .._checks import real
from ..errors import InputError
from .meanings import KINDS, Utterance, alternatives, interpretations

__all__ = ["STANCES", "DEFAULT_NOISE", "Reading", "listen", "usefulness", "speaker", "meant"]

STANCES = ("trust", "distrust")
#: the speaker's noise: with this chance it says any alternative at random (a slip), so that no
#: utterance is impossible; without it an utterance useless to the likelier intention makes the
#: listener pin the attribution on the other one, however small its prior
DEFAULT_NOISE = 0.05
#: P(agree) within this of the threshold is a tie, not acted on (an even attribution and an even
#: own intention give 0.5 up to rounding, which must not decide)
TIE = 1e-9


def _kinds(u: Utterance) -> tuple[str | None, ...]:
    return tuple(r.kind for r in u.referents) + (None,)


def _value(kind: str | None, intention: str, stance: str) -> float:
    """``V(m | i)``: the table in the module docstring."""
    helps = 0.5 if kind is None else (1.0 if kind == intention else 0.0)
    return helps if stance == "trust" else 1.0 - helps


def _literal_listener(u: Utterance) -> tuple[float, ...]:
    lit = u.literal()
    n = sum(lit)
    return tuple(1.0 / n if b else 0.0 for b in lit)


def usefulness(u: Utterance, intention: str, stance: str) -> float:
    """``U(u | i)``: the literal meaning's expected help (trust) or hindrance (distrust) to ``intention``."""
    return sum(p * _value(k, intention, stance) for p, k in zip(_literal_listener(u), _kinds(u)))


def speaker(u: Utterance, intention: str, stance: str, noise: float = DEFAULT_NOISE) -> float:
    """``S1(u | i)``: the chance that a speaker attributing ``intention`` says ``u`` among ``A(u)``."""
    alts = alternatives(u)
    if u not in alts:  # pragma: no cover (alternatives always hold the heard utterance)
        raise AssertionError(u)
    total = sum(usefulness(a, intention, stance) for a in alts)
    chosen = usefulness(u, intention, stance) / total if total > 0 else 1.0 / len(alts)
    return (1.0 - noise) * chosen + noise / len(alts)


def meant(u: Utterance, intention: str, stance: str) -> tuple[float, ...]:
    """``P(m | u, i)`` over ``M``: the object of ``[[u]]`` the speaker steers the actor to."""
    lit = _literal_listener(u)
    w = [p * _value(k, intention, stance) for p, k in zip(lit, _kinds(u))]
    s = sum(w)
    return tuple(x / s for x in w) if s > 0 else lit


@dataclass(frozen=True)
class Reading:
    """The actor's reading of an utterance under one stance (trust or distrust).

    ``interpretations`` labels ``M`` (the referents, then ``"none"``), ``kinds`` gives their kinds
    (``None`` for none) and ``p_interpretation``
    gives ``P(m | u)`` over it; ``p_attributed`` is ``P(iota2 = apple, pear | u)``, the
    attribution after hearing ``u``; ``p_utterance`` is ``P(u)`` under the stance
    (``explained`` is false where it is 0); ``p_helping`` the chance that the speaker helps with
    an apple, a pear; ``p_agree`` the chance that this agrees with ``iota0``; ``act`` the decision."""

    stance: str
    interpretations: tuple[str, ...]
    kinds: tuple[str | None, ...]
    p_interpretation: tuple[float, ...]
    p_attributed: tuple[float, float]
    p_utterance: float
    explained: bool
    p_helping: tuple[float, float]
    p_agree: float
    act: bool

    @property
    def best(self) -> str:
        """The most probable interpretation (the first in ``M``'s order among ties)."""
        p = self.p_interpretation
        return self.interpretations[max(range(len(p)), key=lambda i: (p[i], -i))]

    def p(self, label: str) -> float:
        """``P(m | u)`` of the interpretation labelled ``label`` (e.g. ``"pear (held)"``, ``"none"``)."""
        if label not in self.interpretations:
            raise InputError("interpretation", label, f"use one of {', '.join(self.interpretations)}")
        return self.p_interpretation[self.interpretations.index(label)]

    def p_kind(self, kind: str | None) -> float:
        """The chance that the speaker means an object of ``kind`` (apple, pear; ``None``: none)."""
        if kind is not None and kind not in KINDS:
            raise InputError("kind", kind, "use apple, pear or None (the interpretation none)")
        return sum(p for p, k in zip(self.p_interpretation, self.kinds) if k == kind)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["p_interpretation"] = dict(zip(self.interpretations, self.p_interpretation))
        del d["interpretations"], d["kinds"]
        d["p_kind"] = {"apple": self.p_kind("apple"), "pear": self.p_kind("pear"), "none": self.p_kind(None)}
        d["p_attributed"] = dict(zip(KINDS, self.p_attributed))
        d["p_helping"] = dict(zip(KINDS, self.p_helping))
        d["best"] = self.best
        return d


def _pair(field: str, value) -> tuple[float, float]:
    """P(apple), P(pear) from a probability of apple or a pair summing to 1."""
    hint = "P(apple) as a number in [0, 1], or (P(apple), P(pear)) summing to 1"
    if isinstance(value, (tuple, list)) or getattr(value, "ndim", 0) == 1:
        vals = list(value)
        if len(vals) != 2:
            raise InputError(field, value, hint)
        a = real(field, vals[0], hint, lo=0.0, hi=1.0)
        b = real(field, vals[1], hint, lo=0.0, hi=1.0)
        if abs(a + b - 1.0) > 1e-9:
            raise InputError(field, value, hint)
        return (a, b)
    a = real(field, value, hint, lo=0.0, hi=1.0)
    return (a, 1.0 - a)


def listen(u: Utterance, iota2, iota0, stance: str, *, noise: float = DEFAULT_NOISE, threshold: float = 0.5) -> Reading:
    """The actor's reading of ``u`` under ``stance`` (``"trust"`` or ``"distrust"``), with
    ``iota2`` (what the observer attributes, from PublicSelf) and ``iota0`` (the actor's own
    intention), each P(apple) or (P(apple), P(pear)); the model is the module docstring's."""
    if stance not in STANCES:
        raise InputError("stance", stance, "use trust or distrust")
    if not isinstance(u, Utterance):
        raise InputError("utterance", u, "an Utterance (see ppl_publicself.pragmatics.utterance)")
    prior, own = _pair("iota2", iota2), _pair("iota0", iota0)
    noise = real("noise", noise, "a probability in [0, 1] that the speaker says any alternative at random", lo=0.0, hi=1.0)
    threshold = real("threshold", threshold, "a probability in [0, 1): act when P(agree) exceeds it", lo=0.0, hi=1.0)
    joint = [prior[i] * speaker(u, k, stance, noise) for i, k in enumerate(KINDS)]
    p_u = sum(joint)
    explained = p_u > 0
    post = tuple(j / p_u for j in joint) if explained else prior
    by_intention = [meant(u, k, stance) for k in KINDS]
    p_m = tuple(sum(post[i] * by_intention[i][m] for i in range(2)) for m in range(len(u.referents) + 1))
    helping = post if stance == "trust" else (post[1], post[0])
    p_agree = helping[0] * own[0] + helping[1] * own[1]
    return Reading(stance, interpretations(u.referents), _kinds(u), p_m, post, p_u, explained, helping, p_agree,
                   bool(explained and p_agree > threshold + TIE))
