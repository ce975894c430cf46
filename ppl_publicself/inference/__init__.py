"""How beliefs are computed: exact enumeration and sequential importance sampling.

>>> from ppl_publicself import models, inference
>>> post = inference.infer(episode, models.make("btom"), inference.Enumeration())
>>> post.to_dataframe()
"""

from __future__ import annotations

from .engines import SIS, Enumeration, InferenceError
from .results import Posterior, read_posterior_csv

__all__ = ["infer", "Enumeration", "SIS", "Posterior", "InferenceError", "read_posterior_csv"]


def infer(episode, model, engine=None, *, progress: bool = False) -> Posterior:
    """Run ``engine`` (default :class:`Enumeration`) on ``model`` (a :func:`ppl_publicself.models.make`
    spec, or an already conditioned model) for ``episode``."""
    engine = engine or Enumeration()
    conditioned = model.condition(episode) if hasattr(model, "condition") else model
    return engine.run(conditioned, progress=progress)
