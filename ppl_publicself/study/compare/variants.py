"""The model variants the comparison runs, and the settings they run at."""

from __future__ import annotations

from dataclasses import dataclass

from ... import models
from ...errors import InputError

__all__ = ["Variant", "VARIANTS", "parse_variant", "Settings", "LABELS"]

#: how the report names each perspective
LABELS = {"publicself": "PublicSelf", "btom": "BToM", "privateself": "PrivateSelf"}


@dataclass(frozen=True)
class Variant:
    """A model variant: a perspective (``publicself``, ``btom``, ``privateself``) and a belief mode."""

    model: str
    belief: str

    def __post_init__(self):
        models.get_perspective(self.model)
        if self.belief not in models.BELIEF_MODES:
            raise InputError("belief", self.belief, f"use one of {', '.join(models.BELIEF_MODES)}")

    @property
    def label(self) -> str:
        return f"{LABELS.get(self.model, self.model)} ({self.belief})"

    @property
    def key(self) -> str:
        return f"{self.model}/{self.belief}"


#: every variant the comparison runs by default
VARIANTS = tuple(Variant(m, b) for m in ("publicself", "btom", "privateself") for b in ("deterministic", "probabilistic"))


def parse_variant(text: str) -> Variant:
    """``"publicself/probabilistic"`` (or ``"btom"``, deterministic by default) as a :class:`Variant`."""
    model, slash, belief = str(text).partition("/")
    if slash and not belief:  # "publicself/" names no belief; it is not the default silently
        raise InputError("--models", text, f"a belief after the '/': {', '.join(models.BELIEF_MODES)}; write "
                         "MODEL/BELIEF, e.g. publicself/probabilistic, or MODEL alone for deterministic")
    try:
        return Variant(model, belief or "deterministic")
    except InputError as e:
        raise InputError("--models", text, f"{e.hint}; write MODEL/BELIEF, e.g. publicself/probabilistic or "
                                           "btom/deterministic") from None


@dataclass(frozen=True)
class Settings:
    """The model settings the comparison uses (and the fit searches): see :func:`ppl_publicself.models.make`."""

    rationality: float = 1.0
    p_detect: float = 0.8
    q_away: float = 0.5
    prior_apple: float = 0.5

    def key(self, belief: str) -> tuple:
        """What identifies the posterior: ``p_detect`` and ``q_away`` do not enter deterministic beliefs."""
        if belief == "deterministic":
            return (self.rationality, self.prior_apple)
        return (self.rationality, self.p_detect, self.q_away, self.prior_apple)

    def text(self, belief: str | None = None) -> str:
        names = ("rationality", "prior_apple") if belief == "deterministic" else \
            ("rationality", "p_detect", "q_away", "prior_apple")
        return ", ".join(f"{n} {getattr(self, n):g}" for n in names)
