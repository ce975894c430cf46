"""Literal meanings: the utterances the observer may say, their referents, and what each means.

An utterance is interpreted as the object the observer is steering the actor to: one of the
utterance's *referents* (a fruit in the field that the observer sees, or an object the observer
holds, like the colleague's apple and pear in the paper's figure 1), or *none* (take none of them).
The interpretations of an utterance with referents ``r_1 .. r_n`` are therefore
``M = {r_1, ..., r_n, none}``.

The documented set (``UTTERANCES``), with the literal meaning ``[[u]]`` (the interpretations
the words are true of) written out; for ``other`` and ``not-that`` the first referent ``r_1`` is
*that one*, the object the actor is heading for:

========== ============================ ======================= =========================================
key        words                        referents               literal meaning ``[[u]]`` (a subset of M)
========== ============================ ======================= =========================================
this       "you can get this"           ``r_1..r_n`` shown      ``{r_1, ..., r_n}`` (any object shown)
                                        or held, ``n >= 1``
other      "no, the other one"          that one ``r_1``, the   ``{r_2, ..., r_n}`` (any object of the
                                        contrast set            contrast set but that one)
                                        ``r_2..r_n``, ``n >= 2``
not-that   "not that one"               that one ``r_1``, the   ``{r_2, ..., r_n, none}`` (anything but
                                        others in view          that one, taking nothing included)
                                        ``r_2..r_n``, ``n >= 1``
silence    (nothing said)               as the heard utterance  ``M`` (everything)
========== ============================ ======================= =========================================

As a table over ``M`` for the referents ``(that apple, a pear)`` (1: the words are true of it):

==================== =========== ====== ======
utterance            that apple  pear   none
==================== =========== ====== ======
this (both shown)    1           1      0
this (apple shown)   1           0      0
this (pear shown)    0           1      0
other                0           1      0
not-that             0           1      1
silence              1           1      1
==================== =========== ====== ======

The speaker's *alternatives* (what it could have said instead, :func:`alternatives`) are, in the
context of the heard utterance: showing any non-empty subset of the referents ("you can get this"
with those), "no, the other one" (where there are at least two referents) and "not that one"
when the heard utterance names *that one*, and silence. ``silence`` is an alternative, not an
utterance one can hear.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from itertools import combinations

from ..errors import InputError

__all__ = ["UTTERANCES", "KINDS", "MAX_REFERENTS", "Referent", "Utterance", "parse_utterance", "parse_referents",
           "alternatives", "interpretations"]

#: key -> (the words, what the referents are, the least number of referents)
UTTERANCES = {
    "this": ("you can get this", "the objects the observer shows or holds", 1),
    "other": ("no, the other one", "that one (the object the actor heads for), then the contrast set", 2),
    "not-that": ("not that one", "that one (the object the actor heads for), then the other objects in view", 1),
}
KINDS = ("apple", "pear")
NONE = "none"  #: the interpretation "take none of them"
MAX_REFERENTS = 8  #: the speaker's alternatives include every subset of the referents (2**8 - 1 of them)


@dataclass(frozen=True)
class Referent:
    """An object an utterance refers to: its ``kind`` (apple or pear), and ``fruit``, the
    scenario index of a fruit in the field, or ``None`` for an object the observer holds."""

    kind: str
    fruit: int | None = None

    @property
    def label(self) -> str:
        return f"fruit {self.fruit} ({self.kind})" if self.fruit is not None else f"{self.kind} (held)"


@dataclass(frozen=True)
class Utterance:
    """An utterance of :data:`UTTERANCES` (or ``"silence"``) with its referents, in order; for
    ``other`` and ``not-that`` the first referent is *that one*. ``shown`` (``this`` only, a
    tuple of referent positions) is the subset shown; ``None`` means all of them."""

    key: str
    referents: tuple[Referent, ...]
    shown: tuple[int, ...] | None = None

    @property
    def words(self) -> str:
        return UTTERANCES[self.key][0] if self.key in UTTERANCES else "(silence)"

    def literal(self) -> tuple[bool, ...]:
        """``[[u]]`` over the interpretations ``(r_1, ..., r_n, none)``: the table in the module docstring."""
        n = len(self.referents)
        if self.key == "this":
            shown = range(n) if self.shown is None else self.shown
            return tuple(i in shown for i in range(n)) + (False,)
        if self.key == "other":
            return (False,) + (True,) * (n - 1) + (False,)
        if self.key == "not-that":
            return (False,) + (True,) * (n - 1) + (True,)
        if self.key == "silence":
            return (True,) * (n + 1)
        raise InputError("utterance", self.key, f"use one of {', '.join(UTTERANCES)}")

    def describe(self) -> str:
        refs = [r.label for i, r in enumerate(self.referents) if self.key != "this" or self.shown is None or i in self.shown]
        if self.key in ("other", "not-that"):
            return f'"{self.words}" (that one: {refs[0]}; others: {", ".join(refs[1:]) or "none"})'
        return f'"{self.words}" ({", ".join(refs)})'


def interpretations(referents) -> tuple[str, ...]:
    """The labels of ``M``: each referent's label, then ``"none"``."""
    return tuple(r.label for r in referents) + (NONE,)


def _normal(text: str) -> str:
    return re.sub(r"[^a-z ]+", "", str(text).lower().replace("-", " ")).strip()


_BY_WORDS = {_normal(words): key for key, (words, _, _) in UTTERANCES.items()}
_BY_WORDS.update({_normal(k): k for k in UTTERANCES})
_BY_WORDS.update({"hey you can get this": "this", "the other one": "other", "not that": "not-that"})


def parse_utterance(text) -> str:
    """The key of an utterance given by its key (``this``, ``other``, ``not-that``) or its words
    (case and punctuation aside: ``"Hey, you can get this!"``, ``"No, the other one."``)."""
    key = _BY_WORDS.get(_normal(text)) if isinstance(text, str) else None
    if key is None:
        listed = "; ".join(f'{k} ("{w}")' for k, (w, _, _) in UTTERANCES.items())
        raise InputError("utterance", text, f"use one of {listed}")
    return key


def parse_referents(tokens, *, key: str, n_fruits: int | None = None, kinds=None, seen=None) -> tuple[Referent, ...]:
    """Referents from tokens: ``apple`` or ``pear`` (an object the observer holds), or a whole number
    ``f`` / ``fruit:f`` (fruit ``f`` of the scenario, which the observer must see: it can show only
    those). ``kinds[f]`` and ``seen[f]`` give each fruit's kind and whether the observer sees it;
    without them (no episode) only held objects are allowed."""
    words, what, least = UTTERANCES[key]
    fix = (f'"{words}" needs {least} referent(s) or more ({what}): apple or pear (held by the observer) '
           f"or a fruit index the observer sees, e.g. --referents apple pear")
    if tokens is None or isinstance(tokens, (str, bytes)) or not hasattr(tokens, "__iter__"):
        raise InputError("referents", tokens, fix)
    tokens = list(tokens)
    if len(tokens) < least:
        raise InputError("referents", tokens, fix)
    if len(tokens) > MAX_REFERENTS:
        raise InputError("referents", tokens, f"at most {MAX_REFERENTS} referents (the speaker's alternatives "
                                              "include every subset of them)")
    out, fruits = [], set()
    for i, tok in enumerate(tokens):
        if isinstance(tok, Referent):
            ref = tok
            if ref.kind not in KINDS:
                raise InputError(f"referents[{i}].kind", ref.kind, "use apple or pear")
        elif isinstance(tok, str) and tok.strip().lower() in KINDS:
            ref = Referent(tok.strip().lower())
        else:
            ref = Referent("?", _fruit_index(tok, i, n_fruits))
        if ref.fruit is not None:
            if n_fruits is None or kinds is None:
                raise InputError(f"referents[{i}]", tok, "a fruit in the field needs an episode; use apple or pear "
                                                         "for an object the observer holds")
            f = _fruit_index(ref.fruit, i, n_fruits)
            if f in fruits:
                raise InputError(f"referents[{i}]", tok, f"fruit {f} is named twice; name each fruit once")
            if seen is not None and not seen[f]:
                visible = [j for j in range(n_fruits) if seen[j]]
                raise InputError(f"referents[{i}]", tok, f"the observer does not see fruit {f}, so it cannot show or "
                                 f"point at it; use a fruit it sees ({', '.join(map(str, visible)) or 'none'}) or "
                                 "apple/pear for an object it holds")
            if isinstance(tok, Referent) and tok.kind != kinds[f]:
                raise InputError(f"referents[{i}].kind", tok.kind, f"fruit {f} is {kinds[f]!r} in this scenario; "
                                 "give its index alone (the kind is read from the scenario)")
            fruits.add(f)
            ref = Referent(kinds[f], f)
        out.append(ref)
    return tuple(out)


def _fruit_index(tok, i: int, n_fruits: int | None) -> int:
    text = tok[len("fruit:"):] if isinstance(tok, str) and tok.lower().startswith("fruit:") else tok
    hint = (f"apple or pear (an object the observer holds), or a fruit index "
            f"{'0..' + str(n_fruits - 1) if n_fruits else ''} (as a number or fruit:N)")
    try:
        f = int(text) if isinstance(text, str) and text.strip().lstrip("-").isdigit() else text
    except ValueError:  # pragma: no cover (isdigit guards it)
        f = text
    if isinstance(f, bool) or not isinstance(f, int):
        raise InputError(f"referents[{i}]", tok, hint)
    if n_fruits is not None and not 0 <= f < n_fruits:
        raise InputError(f"referents[{i}]", tok, f"off the scenario's fruits; {hint}")
    return f


def alternatives(u: Utterance) -> tuple[Utterance, ...]:
    """What the speaker could have said instead of ``u`` (``u`` among them; see the module docstring)."""
    refs, n = u.referents, len(u.referents)
    alts = [Utterance("this", refs, None if k == n else shown)  # all shown: the heard "this" itself
            for k in range(1, n + 1) for shown in combinations(range(n), k)]
    if u.key in ("other", "not-that"):
        if n >= 2:
            alts.append(Utterance("other", refs))
        alts.append(Utterance("not-that", refs))
    alts.append(Utterance("silence", refs))
    return tuple(alts)
