"""Posteriors of every (variant, settings, episode), each computed once, and the model's
prediction at every judged step."""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from ... import inference, models
from ...inference.pooling import pool_answers
from .variants import Settings, Variant

__all__ = ["PosteriorCache", "predictions", "COMPARE_PARTICLES"]

#: SIS particles of the comparison's probabilistic variants (a fixed population: the effort does not
#: grow; the largest s.e. is reported). Too few for misleading_pi_p at rationality 2: there SIS runs
#: with seeds 0 and 1 differ by up to 0.5 to 0.6 in P(apple) (step 16, BToM and PublicSelf), within
#: their combined s.e. (0.44 to 0.54), and 8 to 16 of its steps are unresolved; the comparison notes
#: every judged step whose model answer is unresolved. Rerun with more --particles before reading a
#: probabilistic variant's figures on such steps
COMPARE_PARTICLES = 2000


class PosteriorCache:
    """Posteriors of (variant, settings, episode), each computed once: exact enumeration for
    deterministic beliefs, SIS (``particles``, ``seed``) for probabilistic ones. SIS that loses
    every hypothesis explaining a step is rerun once with 4 times the particles (recorded in
    :attr:`notes`)."""

    def __init__(self, episodes: Mapping[str, Any], *, likelihood="pi_meta", particles: int = COMPARE_PARTICLES,
                 seed: int = 0):
        from ...policies.likelihood import get_likelihood

        self.episodes = dict(episodes)
        self.likelihood = get_likelihood(likelihood)
        self.particles, self.seed = int(particles), int(seed)
        self._store: dict = {}
        self._second: dict = {}  # the second seed's posteriors (seed_check)
        self._checks: dict = {}
        self.notes: list[str] = []

    def __contains__(self, item) -> bool:
        variant, settings, name = item
        return (variant, settings.key(variant.belief), name) in self._store

    def get(self, variant: Variant, settings: Settings, name: str):
        key = (variant, settings.key(variant.belief), name)
        if key not in self._store:
            self.fill([(variant, settings, name)])
        return self._store[key]

    def fill(self, keys, *, client=None, progress: bool = False) -> None:
        """Compute, at once, the posteriors of ``keys`` not yet held: ``(variant, settings, name)``
        or ``("seed+1", variant, settings, name)`` (the second seed of :meth:`seed_check`),
        in this process or on a Dask ``client`` (:func:`ppl_publicself.parallel.map_tasks`). Every
        task carries its seed, so the posteriors, and the notes (in the order of ``keys``), are
        the same whoever computes them."""
        from ...parallel import map_tasks

        todo, seen = [], set()
        for k in keys:
            second = k[0] == "seed+1"
            v, st, name = k[1:] if second else k
            if second and v.belief == "deterministic":
                continue
            key = (("seed+1",) if second else ()) + (v, st.key(v.belief), name)
            if key in self._store or key in self._second or key in seen:
                continue
            seen.add(key)
            todo.append((key, v, st, name, self.seed + second))
        done = map_tasks(_posterior, [(self.episodes[name], v, st, self.likelihood, self.particles, seed)
                                      for _, v, st, name, seed in todo],
                         star=True, client=client, desc="compare: posteriors", progress=progress)
        for (key, v, st, name, _), (post, reran) in zip(todo, done):
            if key[0] == "seed+1":
                self._second[key] = post
            else:
                self._store[key] = post
            if reran:
                self.notes.append(f"{v.label} on {name} ({st.text(v.belief)}): SIS lost every hypothesis "
                                  f"with {self.particles} particles; rerun with {4 * self.particles}")

    def seed_check(self, variant: Variant, settings: Settings, name: str) -> dict | None:
        """For a probabilistic variant: the same posterior from a second SIS seed (``seed + 1``),
        its largest difference in P(apple) from the first and that difference in units of their
        combined reported s.e., and the steps where the two disagree beyond their errors by the
        package's one rule (``disagree_steps``, :func:`~ppl_publicself.inference.pooling.pool_answers`:
        further apart than 3 combined s.e. + 0.01); ``None`` for deterministic variants, computed
        exactly. Seeds apart beyond their s.e. mean the sampler's error is understated there."""
        if variant.belief == "deterministic":
            return None
        key = ("seed+1", variant, settings.key(variant.belief), name)
        if key not in self._checks:
            first = self.get(variant, settings, name)
            self.fill([("seed+1", variant, settings, name)])
            other = self._second[key]
            d = np.abs(first.p_apple - other.p_apple)
            se = np.sqrt(sum(np.nan_to_num(np.asarray(x.mc_se, dtype=float), nan=0.0) ** 2 for x in (first, other)))
            z = np.where(se > 0, d / np.maximum(se, 1e-300), np.where(d > 0, np.inf, 0.0))
            k = int(np.argmax(d))
            apart = pool_answers(np.stack([first.p_apple, other.p_apple]), np.stack([first.mc_se, other.mc_se]),
                                 np.zeros((2, len(d)), bool))[3]
            self._checks[key] = {"max_diff": float(d[k]), "step": k, "z": float(np.max(z)),
                                 "disagree_steps": [int(t) for t in np.flatnonzero(apart)]}
        return self._checks[key]


def _posterior(ep, variant: Variant, settings: Settings, likelihood, particles: int, seed: int):
    """One posterior of the comparison (a task) and whether SIS had to rerun with 4 times the particles."""
    spec = models.make(variant.model, belief=variant.belief, likelihood=likelihood,
                       rationality=settings.rationality, p_detect=settings.p_detect, q_away=settings.q_away,
                       prior=(settings.prior_apple, 1.0 - settings.prior_apple))
    if variant.belief == "deterministic":
        return inference.infer(ep, spec, inference.Enumeration(draws=0)), False
    try:
        return inference.infer(ep, spec, inference.SIS(particles=particles, seed=seed, draws=0,
                                                       max_particles=particles)), False
    except inference.InferenceError as e:
        if "SIS lost" not in str(e):
            raise
    return inference.infer(ep, spec, inference.SIS(particles=4 * particles, seed=seed, draws=0,
                                                   max_particles=4 * particles)), True


def predictions(cache: PosteriorCache, variant: Variant, settings: Settings, df) -> tuple[np.ndarray, np.ndarray]:
    """The variant's P(apple) and its Monte Carlo s.e. at every judged (episode, step)."""
    pred, se = np.empty(len(df)), np.empty(len(df))
    for name, idx in df.groupby("episode").indices.items():
        post = cache.get(variant, settings, name)
        steps = df["step"].to_numpy()[idx]
        pred[idx] = post.p_apple[steps]
        se[idx] = np.nan_to_num(np.asarray(post.mc_se, dtype=float), nan=0.0)[steps]
    return pred, se
