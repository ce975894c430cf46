"""Synthetic participants: judgments drawn from a known model variant, for tests and demonstrations.

A synthetic participant answers, at every step ``t`` of every episode, a noisy copy of one
model variant's posterior P(apple) (:func:`ppl_publicself.inference.infer`, row ``t``):

* ``noise_space="probability"`` (default): ``p = clip(P + e, 0, 1)`` with ``e ~ N(0, noise^2)``;
* ``noise_space="logit"``: ``p = sigmoid(logit(P) + e)``, ``P`` first clipped to ``[1e-4, 1 - 1e-4]``;
* ``responder="random"``: ``p ~ Uniform(0, 1)`` at every step, whatever the model says.

Every draw comes from one seeded ``numpy.random.Generator``. The result is a judgments table in the
layout ``compare`` reads (``participant, episode, step, p_apple``, then ``order`` and
``source``), and **every row says ``source = synthetic``**: these are not people, and
:mod:`ppl_publicself.study.compare` labels any analysis of them as synthetic.

::

    publicself synthetic-judgments --model publicself --belief probabilistic --rationality 2 \\
        --participants 20 --seed 0 --out synthetic.csv
"""

from __future__ import annotations

import os
from typing import Any, Mapping, Sequence

import numpy as np

from .._checks import real, whole
from ..errors import InputError

__all__ = ["synthetic_judgments", "judgments_from_curves", "write_judgments", "SOURCE", "NOISE_SPACES", "RESPONDERS"]

#: the value of the ``source`` column on every synthetic row
SOURCE = "synthetic"
NOISE_SPACES = ("probability", "logit")
RESPONDERS = ("model", "random")
#: most synthetic participants one call draws
MAX_PARTICIPANTS = 100_000
_EPS = 1e-4


def judgments_from_curves(curves: Mapping[str, Sequence[float]], *, participants: int = 20, noise: float = 0.1,
                          noise_space: str = "probability", responder: str = "model", seed: int = 0,
                          prefix: str = "synthetic"):
    """Synthetic judgments from given curves: ``curves[episode][t]`` is the P(apple) that every
    participant answers at step ``t`` (plus noise). Returns a pandas DataFrame with columns
    ``participant, episode, step, p_apple, order, source``; each participant sees the episodes in
    its own seeded random order (``order`` = the position 0, 1, ... of the episode in it)."""
    import pandas as pd

    n = whole("participants", participants, f"a whole number of participants from 1 to {MAX_PARTICIPANTS:,}",
              lo=1, hi=MAX_PARTICIPANTS)
    sd = real("noise", noise, "a finite standard deviation >= 0", lo=0.0)
    if noise_space not in NOISE_SPACES:
        raise InputError("noise_space", noise_space, f"use one of {', '.join(NOISE_SPACES)}")
    if responder not in RESPONDERS:
        raise InputError("responder", responder, f"use one of {', '.join(RESPONDERS)}")
    seed = whole("seed", seed, "a whole number >= 0", lo=0)
    if not curves:
        raise InputError("curves", curves, "at least one episode's curve")
    names = list(curves)
    arrays = {}
    for name in names:
        c = np.asarray(curves[name], dtype=float)
        if c.ndim != 1 or not len(c) or not np.isfinite(c).all() or (c < 0).any() or (c > 1).any():
            raise InputError(f"curves[{name!r}]", curves[name], "a non-empty list of probabilities in [0, 1]")
        arrays[name] = c
    rng = np.random.default_rng(seed)
    rows: list[dict[str, Any]] = []
    width = len(str(n - 1))
    for i in range(n):
        pid = f"{prefix}-{i:0{width}d}"
        order = rng.permutation(len(names))
        for pos, k in enumerate(order):
            name = names[k]
            c = arrays[name]
            if responder == "random":
                p = rng.uniform(0.0, 1.0, size=len(c))
            elif noise_space == "probability":
                p = np.clip(c + rng.normal(0.0, sd, size=len(c)), 0.0, 1.0)
            else:
                z = np.log(np.clip(c, _EPS, 1 - _EPS)) - np.log1p(-np.clip(c, _EPS, 1 - _EPS))
                p = 1.0 / (1.0 + np.exp(-(z + rng.normal(0.0, sd, size=len(c)))))
            rows += [{"participant": pid, "episode": name, "step": t, "p_apple": float(v), "order": pos,
                      "source": SOURCE} for t, v in enumerate(p)]
    return pd.DataFrame(rows, columns=["participant", "episode", "step", "p_apple", "order", "source"])


def synthetic_judgments(model: str = "publicself", belief: str = "deterministic", *, rationality: float = 1.0,
                        p_detect: float = 0.8, q_away: float = 0.5, prior_apple: float = 0.5,
                        participants: int = 20, noise: float = 0.1, noise_space: str = "probability",
                        responder: str = "model", seed: int = 0, episodes=None, likelihood="pi_meta",
                        particles: int = 2000, progress: bool = False):
    """Synthetic participants drawn from one model variant (``model``/``belief`` with the given
    settings) on ``episodes`` (a mapping name -> :class:`~ppl_publicself.world.episode.Episode`;
    default the six shipped ones). Posteriors are exact (enumeration) for deterministic beliefs
    and SIS with ``particles`` particles (seed ``seed``) for probabilistic ones; then
    :func:`judgments_from_curves`. Returns ``(table, curves)``: the judgments and the curves they
    were drawn from."""
    from .compare import PosteriorCache, Settings, Variant, default_episodes

    eps = default_episodes() if episodes is None else dict(episodes)
    variant = Variant(model, belief)
    settings = Settings(rationality=rationality, p_detect=p_detect, q_away=q_away, prior_apple=prior_apple)
    cache = PosteriorCache(eps, likelihood=likelihood, particles=particles, seed=seed)
    curves = {}
    if responder == "model":
        from tqdm.auto import tqdm

        for name in tqdm(eps, desc=f"posteriors ({variant.label})", unit="episode", disable=not progress):
            curves[name] = cache.get(variant, settings, name).p_apple
    else:  # a random responder needs only the lengths
        curves = {name: np.full(len(ep.actions), 0.5) for name, ep in eps.items()}
    table = judgments_from_curves(curves, participants=participants, noise=noise, noise_space=noise_space,
                                  responder=responder, seed=seed)
    return table, curves


def write_judgments(table, path: str | os.PathLike, field: str = "--out") -> None:
    """Write a judgments table as CSV (atomically, through :mod:`ppl_publicself.output`)."""
    from ..output import write_text

    write_text(path, table.to_csv(index=False, float_format="%.6f"), field)
