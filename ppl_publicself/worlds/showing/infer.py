"""Running an observer of the showing task on the shared exact engine.

:func:`observe` runs :class:`~ppl_publicself.inference.Enumeration` on an
:class:`~ppl_publicself.worlds.showing.observer.ObserverModel` (every hypothesis enumerated,
nothing dropped: exact); :func:`naive_posterior` does so for the naive observer of one
demonstration.
"""

from __future__ import annotations

from .observer import ObserverModel, ShowingPosterior, naive_observer

__all__ = ["observe", "naive_posterior"]


def observe(model: ObserverModel) -> ShowingPosterior:
    """The exact step-by-step posterior of ``model`` (the shared Enumeration engine)."""
    from ...inference import Enumeration

    return Enumeration(draws=0).run(model)


def naive_posterior(grid, demo, beta: float, actor=None) -> ShowingPosterior:
    """The naive observer's posterior along ``demo`` (a doing teacher at ``beta`` assumed)."""
    return observe(naive_observer(grid, demo, beta, actor))
