"""Interpreting what the observer says, through the intention it attributes (paper sections 2.1, 2.2).

The colleague of the paper's figure 1 holds an apple and a pear; the robot, holding an apple,
walks away, and the colleague says "Hey, you can get this". The robot understands the pear
because it infers that the colleague attributes to it the intention to get a pear (``iota2``,
PublicSelf) and assumes the colleague wants to help it (trust, formula 5); assuming the colleague
wants to obstruct it (distrust, formula 6) it would understand the apple. Whether to act on what
it heard depends on whether the colleague's reading of it is right: on how ``iota2`` compares
with ``iota0``, the robot's own intention.

>>> from ppl_publicself import pragmatics
>>> from ppl_publicself.paper.figure1 import walk_away
>>> res = pragmatics.interpret(walk_away(), 8, "you can get this", ["apple", "pear"])
>>> round(res.trust.p("pear (held)"), 3), round(res.distrust.p("pear (held)"), 3), res.trust.act
(1.0, 0.0, True)

:func:`interpret` takes an episode, a step ``t``, an utterance of the documented set
(:data:`UTTERANCES`: "you can get this", "no, the other one", "not that one") and its referents;
it computes ``iota2`` (PublicSelf's posterior at ``t``) and ``iota0`` (by default the episode's
target, which the actor knows; or PrivateSelf's posterior at ``t``) on the episode cut after
``t`` (nothing later is used), and returns the readings under trust and under distrust
(:class:`Reading`). The literal meanings are tabled in :mod:`.meanings`, the speaker and the
listener in :mod:`.rsa`; :func:`listen` is the same computation from given ``iota2`` and ``iota0``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .._checks import real, whole
from ..errors import InputError
from .meanings import KINDS, MAX_REFERENTS, UTTERANCES, Referent, Utterance, parse_referents, parse_utterance
from .rsa import DEFAULT_NOISE, STANCES, Reading, _pair, listen

__all__ = ["interpret", "listen", "utterance", "Interpretation", "Reading", "Utterance", "Referent", "UTTERANCES",
           "STANCES", "DEFAULT_NOISE", "IOTA0_SOURCES", "MAX_REFERENTS"]

#: where the actor's own intention comes from, besides a given P(apple)
IOTA0_SOURCES = ("target", "privateself")


def utterance(words, referents, episode=None, step: int | None = None) -> Utterance:
    """An :class:`Utterance` from its key or words and its referents' tokens (``apple``/``pear``
    for objects the observer holds, fruit indices for fruits in the field, which the observer must
    see at ``step`` of ``episode``); see :func:`~.meanings.parse_referents`."""
    key = parse_utterance(words)
    if episode is None:
        return Utterance(key, parse_referents(referents, key=key))
    row = episode.steps[min(len(episode.steps) - 1, 0 if step is None else step + 1)]
    kinds = [f.kind for f in episode.scenario.fruits]
    return Utterance(key, parse_referents(referents, key=key, n_fruits=len(kinds), kinds=kinds,
                                          seen=row["observer_sees_fruit"]))


@dataclass(frozen=True)
class Interpretation:
    """What the actor makes of an utterance at step ``step`` of an episode: ``iota2`` and ``iota0``
    as (P(apple), P(pear)), and the readings under ``trust`` and ``distrust``."""

    utterance: Utterance
    step: int | None
    iota2: tuple[float, float]
    iota0: tuple[float, float]
    iota0_source: str
    trust: Reading
    distrust: Reading
    meta: dict = field(default_factory=dict)

    def reading(self, stance: str) -> Reading:
        if stance not in STANCES:
            raise InputError("stance", stance, "use trust or distrust")
        return self.trust if stance == "trust" else self.distrust

    def to_dict(self) -> dict:
        """A JSON-ready record: the utterance, ``iota2``, ``iota0``, both readings and ``meta``."""
        u = self.utterance
        return {"utterance": {"key": u.key, "words": u.words, "referents": [r.label for r in u.referents]},
                "step": self.step, "iota2": dict(zip(KINDS, self.iota2)), "iota0": dict(zip(KINDS, self.iota0)),
                "iota0_source": self.iota0_source,
                "trust": self.trust.to_dict(), "distrust": self.distrust.to_dict(), "meta": dict(self.meta)}

    def report(self) -> str:
        """A few lines of text: what was said, ``iota2``, ``iota0`` and each reading with its decision."""
        name = self.meta.get("episode") or "episode"
        lines = [f"{name}, step {self.step}: {self.utterance.describe()}",
                 f"iota2 (PublicSelf: what the observer attributes): P(apple) = {self.iota2[0]:.3f}, "
                 f"P(pear) = {self.iota2[1]:.3f}",
                 f"iota0 (the actor's own intention, {self.iota0_source}): P(apple) = {self.iota0[0]:.3f}, "
                 f"P(pear) = {self.iota0[1]:.3f}"]
        for r, formula in ((self.trust, 5), (self.distrust, 6)):
            probs = ", ".join(f"{lab} {p:.3f}" for lab, p in zip(r.interpretations, r.p_interpretation))
            if not r.explained:
                decision = "do not act on it (this stance cannot explain the utterance)"
            else:
                decision = ("act on it" if r.act else "do not act on it") + f" (P(agree) = {r.p_agree:.3f})"
            lines.append(f"{r.stance:<8} (formula {formula}): {probs}; the speaker helps with a pear with "
                         f"P = {r.p_helping[1]:.3f}; {decision}")
        return "\n".join(lines)


def _row(post, step: int) -> tuple[float, float]:
    return (float(post.p_apple[step]), float(post.p_pear[step]))


def interpret(episode, step, words, referents, *, model=None, engine=None, iota0="target", noise: float = DEFAULT_NOISE,
              threshold: float = 0.5) -> Interpretation:
    """Interpret ``words`` with ``referents`` said at step ``step`` (a posterior row: after the
    actor's action ``step``) of ``episode``.

    Parameters
    ----------
    episode : :class:`ppl_publicself.world.Episode`
    step : int in ``0 .. len(episode) - 1``
    words : an utterance's key or words (:data:`UTTERANCES`)
    referents : tokens (``apple``/``pear`` held by the observer, fruit indices it sees), in the
        utterance's order (for "no, the other one" and "not that one", *that one* first)
    model : a :func:`ppl_publicself.models.make` spec for ``iota2`` (default PublicSelf,
        deterministic beliefs, the ``pi_meta`` likelihood)
    engine : an inference engine (default :class:`ppl_publicself.inference.Enumeration`)
    iota0 : ``"target"`` (the episode's target: known to the actor), ``"privateself"`` (the
        PrivateSelf posterior at ``step`` from ``model``'s settings) or P(apple) / (P(apple), P(pear))
    noise, threshold : the speaker's noise and the decision's threshold (:mod:`.rsa`)

    Only the episode up to ``step`` is used: the models run on ``episode.prefix(step + 1)``.
    """
    from .. import inference, models
    from ..world import Episode

    if not isinstance(episode, Episode):
        raise InputError("episode", type(episode).__name__, "an Episode (Episode.load(path), a shipped episode "
                         "from ppl_publicself.paper.episodes.shipped_episode, or a replay)")
    n = len(episode)
    if n < 1:
        raise InputError("episode", "0 actions", "an episode with at least one action")
    step = whole("step", step, f"a whole number in 0..{n - 1} (a step of this {n}-action episode)", lo=0, hi=n - 1)
    u = utterance(words, referents, episode, step)
    noise = real("noise", noise, "a probability in [0, 1] that the speaker says any alternative at random", lo=0.0, hi=1.0)
    threshold = real("threshold", threshold, "a probability in [0, 1]: act when P(agree) exceeds it", lo=0.0, hi=1.0)
    if isinstance(iota0, str) and iota0 not in IOTA0_SOURCES:
        raise InputError("iota0", iota0, f"use {' or '.join(IOTA0_SOURCES)}, or P(apple) as a number in [0, 1]")
    own = None if isinstance(iota0, str) else _pair("iota0", iota0)
    spec = models.make("publicself") if model is None else model
    if isinstance(spec, type) or not callable(getattr(spec, "condition", None)) or not hasattr(spec, "replace"):
        raise InputError("model", model, "a model spec from models.make(...) (not one already conditioned on an "
                         "episode: it would see the steps after `step`)")
    engine = inference.Enumeration() if engine is None else engine
    seen = episode.prefix(step + 1)  # nothing after `step` reaches the models
    iota2 = _row(inference.infer(seen, spec, engine), step)
    if iota0 == "target":
        if episode.target not in KINDS:
            raise InputError("iota0", iota0, f"the episode's target is {episode.target!r}; give P(apple) instead")
        own, source = ((1.0, 0.0) if episode.target == "apple" else (0.0, 1.0)), f"the episode's target, {episode.target}"
    elif iota0 == "privateself":
        own, source = _row(inference.infer(seen, spec.replace(perspective="privateself"), engine), step), "PrivateSelf"
    else:
        source = "given"
    trust = listen(u, iota2, own, "trust", noise=noise, threshold=threshold)
    distrust = listen(u, iota2, own, "distrust", noise=noise, threshold=threshold)
    meta = {"episode": episode.meta.get("name"), "policy": episode.policy, "target": episode.target,
            "model": getattr(spec, "perspective", None), "belief": getattr(spec, "belief", None),
            "engine": getattr(engine, "name", type(engine).__name__), "noise": float(noise),
            "threshold": float(threshold)}
    return Interpretation(u, step, iota2, _pair("iota0", own), source, trust, distrust, meta)
