"""How beliefs are computed: exact enumeration and sequential importance sampling.

>>> from ppl_publicself import models, inference
>>> post = inference.infer(episode, models.make("btom"), inference.Enumeration())
>>> post.to_dataframe()
"""

from __future__ import annotations

from ..errors import InputError
from ..world.episode import Episode
from .engines import SIS, Enumeration, InferenceError
from .arviz import chains_to_inference_data, infer_chains
from .results import Posterior, read_posterior_csv

__all__ = ["infer", "infer_chains", "Enumeration", "SIS", "Posterior", "InferenceError", "read_posterior_csv",
           "chains_to_inference_data"]


def infer(episode, model, engine=None, *, progress: bool = False) -> Posterior:
    """Run ``engine`` (default :class:`Enumeration`) on ``model`` (a :func:`ppl_publicself.models.make`
    spec, or an already conditioned model) for ``episode``; ``meta["episode"]`` of the result
    records the episode's name, type, policy, seed and target where it has them."""
    engine = Enumeration() if engine is None else engine
    if isinstance(engine, type) or not callable(getattr(engine, "run", None)):
        raise InputError("engine", engine, "an engine instance: inference.Enumeration() or inference.SIS(particles=...)")
    conditioned = model.condition(episode) if not isinstance(model, type) and hasattr(model, "condition") else model
    if isinstance(conditioned, type) or not hasattr(conditioned, "substeps"):
        raise InputError("model", model, "a model from models.make(...) (or one conditioned on an episode)")
    post = engine.run(conditioned, progress=progress)
    if isinstance(episode, Episode):
        post.meta["episode"] = _episode_meta(episode)
    return post


def _episode_meta(episode) -> dict:
    """What identifies ``episode`` (``None`` where it does not say): its name (shipped episodes
    carry one), type, policy, seed and target."""
    meta = episode.meta
    return {"name": meta.get("name"), "type": meta.get("episode_type"), "policy": episode.policy,
            "seed": episode.seed, "target": episode.target}
