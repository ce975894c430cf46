"""How beliefs are computed: exact enumeration and sequential importance sampling.

>>> from ppl_publicself import models, inference
>>> post = inference.infer(episode, models.make("btom"), inference.Enumeration())
>>> post.to_dataframe()
"""

from __future__ import annotations

import importlib

from ..errors import InputError
from .pooling import pool
from .posterior_csv import read_posterior_csv
from .results import Posterior

# the engines and the ArviZ export load torch, Pyro and ArviZ (seconds): loaded on first use, so
# that reading a posterior CSV (``publicself plot``) needs pandas only
_LAZY = {"SIS": ".engines", "Enumeration": ".engines", "InferenceError": ".engines",
         "chains_to_inference_data": ".arviz"}


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = ["infer", "infer_many", "infer_chains", "pool", "Enumeration", "SIS", "Posterior", "InferenceError", "read_posterior_csv",
           "chains_to_inference_data"]


def infer(episode, model, engine=None, *, progress: bool = False) -> Posterior:
    """Run ``engine`` (default :class:`Enumeration`) on ``model`` (a :func:`ppl_publicself.models.make`
    spec, or an already conditioned model) for ``episode``; ``meta["episode"]`` of the result
    records the episode's name, type, policy, seed and target where it has them."""
    from ..world.episode import Episode
    from .engines import Enumeration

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


def infer_many(episodes, model, engine=None, *, workers: int | None = None, scheduler: str | None = None,
               client=None, progress: bool = True) -> list[Posterior]:
    """:func:`infer` for every episode of ``episodes``, the posteriors in input order: here, on a
    local Dask cluster of ``workers`` processes, on an existing cluster (``scheduler``), or on a
    ``distributed.Client`` (see :mod:`ppl_publicself.parallel`). Every episode runs with the
    engine's own seed, so each posterior is the same bits as ``infer(episode, model, engine)``,
    whoever ran it. ``model`` and a likelihood inside it must pickle (the shipped ones do; a
    likelihood registered in this process only must be installed on the workers).

    >>> posts = inference.infer_many(episodes, models.make("btom"), inference.Enumeration(), workers=2)
    """
    from ..parallel import map_tasks
    from .engines import Enumeration

    episodes = list(episodes)
    engine = Enumeration() if engine is None else engine
    return map_tasks(infer, [(ep, model, engine) for ep in episodes], star=True, workers=workers,
                     scheduler=scheduler, client=client, desc="infer", progress=progress)


def infer_chains(episode, model, engine=None, *, chains: int = 4, progress: bool = False, workers: int | None = None,
                 scheduler: str | None = None, client=None) -> list[Posterior]:
    """Run ``engine`` (default ``Enumeration()``) ``chains`` times on ``model`` for ``episode``,
    with seeds ``engine.seed``, ``engine.seed + 1``, ...: a list of posteriors for
    :func:`chains_to_inference_data` (ArviZ's ``chain``). SIS runs from different seeds are
    independent, so their spread (``r_hat``) shows the sampler's Monte Carlo error; exact
    enumeration gives the same probabilities every time (only its draws differ), so one chain is
    the honest export there.

    ``workers`` / ``scheduler`` / ``client`` run the chains on a Dask cluster, as
    :func:`infer_many` does: each carries its seed, so the posteriors are the same bits wherever they run.

    >>> posts = inference.infer_chains(episode, spec, inference.SIS(particles=500), chains=4)
    >>> idata = inference.chains_to_inference_data(posts)
    >>> pooled = inference.pool(inference.infer_chains(episode, spec, inference.SIS(seed=0), chains=3, workers=2))
    """
    from dataclasses import is_dataclass, replace

    from .._checks import whole
    from .engines import Enumeration

    n = whole("chains", chains, "a whole number >= 1 of chains (independent runs, seeds seed, seed + 1, ...)", lo=1)
    engine = Enumeration() if engine is None else engine
    seed = getattr(engine, "seed", None)
    if isinstance(engine, type) or not is_dataclass(engine) or seed is None:
        raise InputError("engine", engine, "an engine instance with a seed: inference.SIS(particles=...) or "
                         "inference.Enumeration()")
    seed = whole("seed", seed, "a whole number >= 0", lo=0)
    engines = [replace(engine, seed=seed + i) for i in range(n)]
    if workers is None and scheduler is None and client is None:  # here, one after another, each with its bar
        return [infer(episode, model, eng, progress=progress) for eng in engines]
    from ..parallel import map_tasks

    return map_tasks(infer, [(episode, model, eng) for eng in engines], star=True, workers=workers,
                     scheduler=scheduler, client=client, desc="chains", progress=progress)


def _episode_meta(episode) -> dict:
    """What identifies ``episode`` (``None`` where it does not say): its name (shipped episodes
    carry one), type, policy, seed and target."""
    meta = episode.meta
    return {"name": meta.get("name"), "type": meta.get("episode_type"), "policy": episode.policy,
            "seed": episode.seed, "target": episode.target}
