"""``publicself compare``: people's judgments against every model variant (the paper's section 5).

::

    publicself compare judgments.csv --out comparison/
    publicself compare judgments.csv --out comparison/ --fit                 # rationality by grid, held out
    publicself compare judgments.csv --out comparison/ --episodes mine.json  # an episode of your own

**Input.** A judgments CSV with (at least) the columns ``participant, episode, step, p_apple``:
``episode`` names an episode (the six shipped ones, ``simple_pi_a`` ..., or one given with
``--episodes``), ``step`` is ``t``, the row of the model's posterior
(:func:`ppl_publicself.inference.infer`: row ``t`` is after action ``t``, ``0 .. T - 1``), and
``p_apple`` in ``[0, 1]`` is the participant's P(the actor wants an apple) there. Other columns
(``rt_ms``, ``order``, ...) are kept and ignored. A column ``source`` labels where rows came from;
rows labelled ``synthetic`` (:mod:`ppl_publicself.study.synthetic`) are reported as synthetic
everywhere, and nothing is called human data unless the file says it came from the experiment
(``source = experiment``). Every value is checked; a bad one is an
:class:`~ppl_publicself.errors.InputError` naming the file, the line, the column, the value and
the fix.

**Model variants** (:data:`VARIANTS`): PublicSelf and BToM in both belief modes, and PrivateSelf
in both (its two modes differ: the actor's own perception is uncertain in the probabilistic one).
Deterministic beliefs are computed exactly (:class:`~ppl_publicself.inference.Enumeration`);
probabilistic ones by SIS with ``particles`` particles (seeded), whose Monte Carlo standard error
is carried into the tables (the largest s.e. of every variant) and the curves (bands of +/- 3
s.e.). That s.e. can understate the error where SIS loses every hypothesis that explains a later
step (see :data:`COMPARE_PARTICLES`), so every probabilistic posterior is also run with a second
seed (``seed + 1``, :meth:`PosteriorCache.seed_check`), and a note names each episode where the two
differ by more than 3 combined s.e. (and 0.05). Posteriors are computed once per (variant, settings, episode) in a run
(:class:`PosteriorCache`). With the observer's assumed cone equal to the true one, deterministic
PublicSelf and deterministic BToM give the same curve by construction (an identity): they tie,
and the ranking says so.

**Exclusion rule** (the paper excluded two participants who read the actor's intention from its
spawn point, against instruction (iv)); on by default, ``exclude=False`` / ``--no-exclude`` turns
it off. The *pre-action steps* of an episode are the steps ``t`` before the first step at which
the observer sees an action (``action_observed`` of the observer's model, BToM): there nothing
about the intention has been seen, and the ideal answer is 0.5. A participant whose mean
``|p_apple - 0.5|`` over all their pre-action answers exceeds ``exclude_threshold`` (default
:data:`EXCLUDE_THRESHOLD` = 0.2: an answer of 0.7 or 0.3 at every such step) is excluded from
every figure and table; one with no pre-action answers cannot be judged and is kept. The report
lists every participant with their deviation and the verdict. On the shipped episodes only the
misleading ones have pre-action steps (steps 0-5 of ``misleading_pi_a`` and 0-3 of
``misleading_pi_p``); the observer sees the first action of the others. A participant drawn from
PrivateSelf (which knows its own intention from the first step) is excluded by this rule, as it
should be: it answers before it has seen anything.

**Outputs** (``out``, written aside and swapped in whole): ``summary.json`` (a list of rows
``{"model", "belief", "type", "episode", "r", "ci_low", "ci_high", "n", ...}``: Pearson r over
participant-steps per episode type (``episode`` null), per episode, and pooled (``type``
``"all"``), with percentile bootstrap intervals over participants), ``ranking.csv``,
``aligned.csv`` (every judgment beside every variant's P(apple)), ``exclusions.csv``,
``participants.csv`` (r and mean squared difference of each participant against each variant),
``reliability.json`` (split-half reliability of the people, Spearman-Brown corrected: the noise
ceiling of a model's correlation with the people's mean curve), ``fit.json`` (with ``fit``),
figures (``figures/scatter.png`` as the paper's figure 8, ``figures/steps_<episode>.png`` as its
figures 7, 9 and 10, ``figures/ranking.png``) and ``report.md`` / ``report.html``.

**Bootstrap.** ``bootstrap`` resamples of the participants (with replacement; seed ``seed``), the
same resamples for every variant and group; r is recomputed on each resample's participant-steps
and the interval is its 2.5 and 97.5 percentiles. Groups where r is undefined (a constant model
curve, as deterministic PublicSelf's is on the blind episodes: even odds throughout) have
``r = null``.

**Fitting** (``fit=True`` / ``--fit``). Settings are chosen on a grid (default
:data:`DEFAULT_GRID`: rationality 0.25, 0.5, 1, 2, 4; ``p_detect``, ``q_away`` and
``prior_apple`` may be added) by leave-one-episode-out cross-validation: for each episode, the
grid point with the best score (``fit_score="mse"``, the mean squared difference between
people and model over participant-steps, default; or ``"r"``, the pooled Pearson r) on the
*other* episodes predicts the held-out one. The fitted rows of the summary and the fitted ranking
report only these held-out predictions. ``p_detect`` and ``q_away`` do not enter deterministic
beliefs and are ignored there.
"""

from __future__ import annotations

import itertools
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from .. import inference, models
from ..errors import InputError

__all__ = ["compare", "compare_into", "read_judgments", "Variant", "Settings", "VARIANTS", "PosteriorCache",
           "default_episodes", "load_episodes", "parse_variant", "parse_grid", "pearson", "bootstrap_r",
           "split_half", "pre_action_steps", "exclusions", "fit_loeo", "COMPARISON_FILES", "EXCLUDE_THRESHOLD",
           "DEFAULT_GRID", "REQUIRED_COLUMNS", "FIT_PARAMS", "COMPARE_PARTICLES"]

#: the columns every judgments CSV has (in any order; others are kept and ignored)
REQUIRED_COLUMNS = ("participant", "episode", "step", "p_apple")
#: the exclusion rule's threshold on the mean |p_apple - 0.5| at pre-action steps
EXCLUDE_THRESHOLD = 0.2
#: the settings the fit may search, and their ranges
FIT_PARAMS = {"rationality": (0.0, 1000.0), "p_detect": (0.0, 1.0), "q_away": (0.0, 1.0), "prior_apple": (0.0, 1.0)}
#: the default fit grid: rationality only
DEFAULT_GRID = {"rationality": (0.25, 0.5, 1.0, 2.0, 4.0)}
#: SIS particles of the comparison's probabilistic variants (about 40 s for the six shipped episodes
#: on one core; the largest s.e. is reported). Too few for misleading_pi_p: there SIS runs with
#: seeds 0 and 1 differ by up to 1.0 in P(apple) (rationality 2), far beyond their genealogy s.e.
#: (the sampler's known failure mode); rerun with another --seed and more --particles before
#: reading a probabilistic variant's figures on that episode
COMPARE_PARTICLES = 2000
#: what a comparison folder holds; an earlier one with only these entries may be replaced whole
COMPARISON_FILES = ("report.md", "report.html", "summary.json", "ranking.csv", "aligned.csv", "exclusions.csv",
                    "participants.csv", "reliability.json", "fit.json", "figures")
#: curves closer than this at every judged step are called identical (a tie in the ranking)
IDENTICAL = 1e-9

_LABELS = {"publicself": "PublicSelf", "btom": "BToM", "privateself": "PrivateSelf"}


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
        return f"{_LABELS.get(self.model, self.model)} ({self.belief})"

    @property
    def key(self) -> str:
        return f"{self.model}/{self.belief}"


#: every variant the comparison runs by default
VARIANTS = tuple(Variant(m, b) for m in ("publicself", "btom", "privateself") for b in ("deterministic", "probabilistic"))


def parse_variant(text: str) -> Variant:
    """``"publicself/probabilistic"`` (or ``"btom"``, deterministic by default) as a :class:`Variant`."""
    model, _, belief = str(text).partition("/")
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


# ---------------------------------------------------------------------- episodes and posteriors
def default_episodes() -> dict:
    """The six shipped episodes, by name."""
    from ..paper.episodes import SHIPPED, shipped_episode

    return {name: shipped_episode(name) for name in SHIPPED}


def load_episodes(paths: Iterable[str | os.PathLike] = (), *, shipped: bool = True) -> dict:
    """The shipped episodes (unless ``shipped=False``) plus episode files ``paths``; an episode's
    name is its ``name`` field, else its file name without ``.json``. Two episodes of one name are
    refused."""
    from ..world.episode import Episode

    eps = default_episodes() if shipped else {}
    for p in paths:
        p = Path(p)
        if not p.is_file():
            raise InputError("--episodes", str(p), "no such episode file; give the path of an episode JSON "
                                                    "(`publicself simulate ... --out FILE.json` writes one)")
        ep = Episode.load(p)
        name = str(ep.meta.get("name") or p.stem)
        if name in eps:
            raise InputError("--episodes", str(p), f"an episode named {name!r} is already known (shipped, or an earlier "
                                                    "file); rename the file or set its 'name' field")
        ep.meta["name"] = name
        eps[name] = ep
    return eps


def episode_type(ep) -> str:
    """The episode's type (``simple``, ``misleading``, ``blind``) from its ``episode_type`` field, else ``untyped``."""
    return str(ep.meta.get("episode_type") or "untyped")


class PosteriorCache:
    """Posteriors of (variant, settings, episode), each computed once: exact enumeration for
    deterministic beliefs, SIS (``particles``, ``seed``) for probabilistic ones. SIS that loses
    every hypothesis explaining a step is rerun once with 4 times the particles (recorded in
    :attr:`notes`)."""

    def __init__(self, episodes: Mapping[str, Any], *, likelihood="pi_meta", particles: int = COMPARE_PARTICLES,
                 seed: int = 0):
        from ..policies.likelihood import get_likelihood

        self.episodes = dict(episodes)
        self.likelihood = get_likelihood(likelihood)
        self.particles, self.seed = int(particles), int(seed)
        self._store: dict = {}
        self.notes: list[str] = []

    def __contains__(self, item) -> bool:
        variant, settings, name = item
        return (variant, settings.key(variant.belief), name) in self._store

    def get(self, variant: Variant, settings: Settings, name: str):
        key = (variant, settings.key(variant.belief), name)
        if key not in self._store:
            self._store[key] = self._run(variant, settings, name)
        return self._store[key]

    def seed_check(self, variant: Variant, settings: Settings, name: str) -> dict | None:
        """For a probabilistic variant: the same posterior from a second SIS seed (``seed + 1``),
        its largest difference in P(apple) from the first and that difference in units of their
        combined reported s.e. (``None`` for deterministic variants, computed exactly). A seed
        spread far beyond the s.e. means the sampler's error is understated on that episode."""
        if variant.belief == "deterministic":
            return None
        key = ("seed+1", variant, settings.key(variant.belief), name)
        if key not in self._store:
            first = self.get(variant, settings, name)
            self.seed += 1
            try:
                other = self._run(variant, settings, name)
            finally:
                self.seed -= 1
            d = np.abs(first.p_apple - other.p_apple)
            se = np.sqrt(sum(np.nan_to_num(np.asarray(x.mc_se, dtype=float), nan=0.0) ** 2 for x in (first, other)))
            z = np.where(se > 0, d / np.maximum(se, 1e-300), np.where(d > 0, np.inf, 0.0))
            k = int(np.argmax(d))
            self._store[key] = {"max_diff": float(d[k]), "step": k, "z": float(np.max(z))}
        return self._store[key]

    def _run(self, variant: Variant, settings: Settings, name: str):
        ep = self.episodes[name]
        spec = models.make(variant.model, belief=variant.belief, likelihood=self.likelihood,
                           rationality=settings.rationality, p_detect=settings.p_detect, q_away=settings.q_away,
                           prior=(settings.prior_apple, 1.0 - settings.prior_apple))
        if variant.belief == "deterministic":
            return inference.infer(ep, spec, inference.Enumeration(draws=0))
        try:
            return inference.infer(ep, spec, inference.SIS(particles=self.particles, seed=self.seed, draws=0,
                                                                      max_particles=self.particles))
        except inference.InferenceError as e:
            if "SIS lost" not in str(e):
                raise
        post = inference.infer(ep, spec, inference.SIS(particles=4 * self.particles, seed=self.seed, draws=0,
                                                                  max_particles=4 * self.particles))
        self.notes.append(f"{variant.label} on {name} ({settings.text(variant.belief)}): SIS lost every hypothesis "
                          f"with {self.particles} particles; rerun with {4 * self.particles}")
        return post


def pre_action_steps(cache: PosteriorCache, name: str) -> int:
    """How many steps of episode ``name`` come before the first step at which the observer sees an
    action (``action_observed`` of deterministic BToM): steps ``0 .. k - 1`` are pre-action (all of
    them if the observer never sees an action)."""
    seen = np.flatnonzero(np.asarray(cache.get(Variant("btom", "deterministic"), Settings(), name).action_observed,
                                     dtype=bool))
    return int(seen[0]) if len(seen) else len(cache.episodes[name].actions)


# ---------------------------------------------------------------------- reading the judgments
def _where(line: int, column: str) -> str:
    return f"line {line}, column {column!r}"


def read_judgments(source, episodes: Mapping[str, Any]):
    """Read and check a judgments table (a CSV path, or a pandas DataFrame); returns a DataFrame
    with the four :data:`REQUIRED_COLUMNS` typed (``participant`` str, ``episode`` str, ``step``
    int, ``p_apple`` float), a column ``type`` (the episode's type), ``source`` (``""`` where the
    file has none) and ``line`` (the CSV line of the row: the header is line 1). Every episode must
    be in ``episodes`` and every step in ``0 .. T - 1``; a participant answers one step once."""
    import pandas as pd

    if isinstance(source, pd.DataFrame):
        df, where = source.astype(str).copy(), "judgments table"
    else:
        path = Path(source)
        where = str(path)
        if not path.is_file():
            raise InputError("judgments", where, "no such file; give the path of a judgments CSV with the columns "
                                                 "participant, episode, step, p_apple")
        try:
            df = pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True)
        except UnicodeDecodeError as e:
            raise InputError("judgments", where, f"not UTF-8 text ({e.reason} at byte {e.start}); save the CSV as "
                                                 "UTF-8") from None
        except pd.errors.EmptyDataError:
            raise InputError("judgments", where, "the file is empty; a judgments CSV has a header line "
                                                 "participant,episode,step,p_apple and one line per answer") from None
        except pd.errors.ParserError as e:
            raise InputError("judgments", where, f"not a well-formed CSV ({' '.join(str(e).split())}); every line "
                                                 "needs as many fields as the header") from None
    df.columns = [str(c).strip() for c in df.columns]
    missing = [c for c in REQUIRED_COLUMNS if c not in df.columns]
    if missing:
        raise InputError("columns", list(df.columns), f"the judgments lack {', '.join(repr(c) for c in missing)}; "
                                                      f"the header needs {', '.join(REQUIRED_COLUMNS)}", source=where)
    if not len(df):
        raise InputError("judgments", where, "no rows below the header; there is nothing to compare")
    lines = np.arange(len(df)) + 2
    out = pd.DataFrame({"line": lines})
    part = df["participant"].astype(str).str.strip()
    for i in np.flatnonzero((part == "").to_numpy()):
        raise InputError(_where(lines[i], "participant"), df["participant"].iloc[i],
                         "an empty participant id; every answer needs the id of who gave it", source=where)
    out["participant"] = part.to_numpy()
    ep_names = df["episode"].astype(str).str.strip()
    known = set(episodes)
    for i in np.flatnonzero(~ep_names.isin(known).to_numpy()):
        raise InputError(_where(lines[i], "episode"), df["episode"].iloc[i],
                         f"unknown episode; known: {', '.join(sorted(known))}; pass the episode's file with "
                         "--episodes FILE.json", source=where)
    out["episode"] = ep_names.to_numpy()
    steps = pd.to_numeric(df["step"].str.strip(), errors="coerce").to_numpy(dtype=float)
    for i in np.flatnonzero(~np.isfinite(steps) | (steps != np.round(steps))):
        raise InputError(_where(lines[i], "step"), df["step"].iloc[i],
                         "not a whole number; step is t, the row of the model's posterior (0 .. T - 1)", source=where)
    out["step"] = steps.astype(np.int64)
    lengths = out["episode"].map({n: len(ep.actions) for n, ep in episodes.items()}).to_numpy()
    for i in np.flatnonzero((out["step"].to_numpy() < 0) | (out["step"].to_numpy() >= lengths)):
        raise InputError(_where(lines[i], "step"), df["step"].iloc[i],
                         f"out of range for episode {out['episode'].iloc[i]!r}, which has steps 0 .. {lengths[i] - 1} "
                         "(step t is after action t)", source=where)
    p = pd.to_numeric(df["p_apple"].str.strip(), errors="coerce").to_numpy(dtype=float)
    for i in np.flatnonzero(~np.isfinite(p)):
        raise InputError(_where(lines[i], "p_apple"), df["p_apple"].iloc[i],
                         "not a number; p_apple is a probability from 0 to 1", source=where)
    for i in np.flatnonzero((p < 0) | (p > 1)):
        hint = "a probability from 0 to 1" + ("; a slider's 0-100 value must be divided by 100" if p[i] <= 100 else "")
        raise InputError(_where(lines[i], "p_apple"), df["p_apple"].iloc[i], f"out of range: {hint}", source=where)
    out["p_apple"] = p
    dup = out.duplicated(["participant", "episode", "step"], keep=False).to_numpy()
    if dup.any():
        first = np.flatnonzero(dup)[0]
        same = out[(out["participant"] == out["participant"].iloc[first]) & (out["episode"] == out["episode"].iloc[first])
                   & (out["step"] == out["step"].iloc[first])]
        raise InputError(f"lines {', '.join(str(v) for v in same['line'])}", out["participant"].iloc[first],
                         f"participant {out['participant'].iloc[first]!r} answers episode {out['episode'].iloc[first]!r} "
                         f"step {int(out['step'].iloc[first])} more than once; keep one answer per step", source=where)
    out["source"] = df["source"].astype(str).str.strip().to_numpy() if "source" in df.columns else ""
    out["type"] = out["episode"].map({n: episode_type(ep) for n, ep in episodes.items()}).to_numpy()
    return out


def data_label(df) -> dict[str, Any]:
    """Where the judgments came from, as the ``source`` column says: ``data`` is ``"synthetic"``
    (every row labelled so), ``"experiment"`` (every row from the experiment), ``"mixed"``,
    ``"unlabelled"`` (no ``source`` column or empty values) or the one other value; ``text`` is
    the sentence the report uses. Only ``"experiment"`` is called participants' data."""
    sources = sorted(set(df["source"]))
    per = df.groupby("participant")["source"].agg(lambda s: "synthetic" if (s == "synthetic").all() else "other")
    n_syn, n_all = int((per == "synthetic").sum()), len(per)
    if sources == ["synthetic"]:
        data, text = "synthetic", (f"SYNTHETIC participants ({n_all}, drawn from a model by "
                                   "`ppl_publicself.study.synthetic`): not human data")
    elif sources == ["experiment"]:
        data, text = "experiment", f"judgments of {n_all} participants recorded by the experiment (source = experiment)"
    elif sources == [""]:
        data, text = "unlabelled", (f"judgments of {n_all} participants of unstated origin (the file has no source "
                                    "label; nothing here says whether they are people)")
    elif len(sources) == 1:
        data, text = sources[0], f"judgments of {n_all} participants whose source column says {sources[0]!r}"
    else:
        data, text = "mixed", (f"a MIX of sources ({', '.join(repr(s) for s in sources)}): {n_syn} of {n_all} "
                               "participants are synthetic")
    return {"data": data, "text": text, "sources": sources, "synthetic_participants": n_syn, "participants": n_all}


# ---------------------------------------------------------------------- statistics
def pearson(x, y) -> float:
    """Pearson r of ``x`` and ``y``; NaN when either is constant (or has fewer than two values)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if len(x) < 2:
        return float("nan")
    dx, dy = x - x.mean(), y - y.mean()
    vx, vy = float(dx @ dx), float(dy @ dy)
    if vx <= 1e-24 * len(x) or vy <= 1e-24 * len(x):
        return float("nan")
    return float(dx @ dy / math.sqrt(vx * vy))


def _participant_sums(x, y, pid, n_p) -> np.ndarray:
    """Per participant: count, sum x, sum y, sum x^2, sum y^2, sum xy (of x, y centred on their means)."""
    dx, dy = x - x.mean(), y - y.mean()
    return np.stack([np.bincount(pid, weights=w, minlength=n_p)
                     for w in (np.ones_like(dx), dx, dy, dx * dx, dy * dy, dx * dy)], axis=1)


def _r_of_sums(S: np.ndarray) -> np.ndarray:
    n, sx, sy, sxx, syy, sxy = np.moveaxis(S, -1, 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        vx, vy = sxx - sx * sx / n, syy - sy * sy / n
        r = (sxy - sx * sy / n) / np.sqrt(vx * vy)
    bad = ~(n >= 2) | ~(vx > 1e-24 * np.maximum(n, 1)) | ~(vy > 1e-24 * np.maximum(n, 1))
    return np.where(bad, np.nan, np.clip(r, -1.0, 1.0))


def bootstrap_counts(n_participants: int, resamples: int, seed: int) -> np.ndarray:
    """``resamples`` x ``n_participants`` counts: how often each participant is drawn in each
    resample of the participants with replacement (one seeded generator)."""
    rng = np.random.default_rng(seed)
    return rng.multinomial(n_participants, np.full(n_participants, 1.0 / n_participants), size=resamples)


def bootstrap_r(x, y, pid, counts: np.ndarray, level: float = 0.95) -> tuple[float, float]:
    """Percentile bootstrap interval of Pearson r over participants: ``pid[i]`` is the index of the
    participant of point ``i``; ``counts`` from :func:`bootstrap_counts`. NaN when fewer than half
    the resamples give a defined r."""
    x, y, pid = np.asarray(x, float), np.asarray(y, float), np.asarray(pid, int)
    if len(x) < 2:
        return float("nan"), float("nan")
    S = _participant_sums(x, y, pid, counts.shape[1])
    rs = _r_of_sums(counts @ S)
    ok = rs[np.isfinite(rs)]
    if len(ok) < 0.5 * len(rs):
        return float("nan"), float("nan")
    a = (1 - level) / 2
    lo, hi = np.quantile(ok, [a, 1 - a])
    return float(lo), float(hi)


def split_half(values: np.ndarray, *, splits: int = 200, seed: int = 0) -> dict[str, Any]:
    """Split-half reliability of the people's mean curve: ``values`` is participants x cells
    (episode-steps; NaN where a participant did not answer). Each of ``splits`` random halves of
    the participants (seeded) gives the Pearson r between the two halves' mean answers over the
    cells both halves answered, corrected by Spearman-Brown (``2 r / (1 + r)``) to the full
    group. Returns the mean corrected value (``reliability``), its 2.5 and 97.5 percentiles over
    the splits, and the uncorrected mean ``r_half``; NaN with fewer than two participants."""
    values = np.asarray(values, dtype=float)
    n = values.shape[0]
    nan = {"reliability": float("nan"), "low": float("nan"), "high": float("nan"), "r_half": float("nan"),
           "splits": 0, "participants": int(n)}
    if n < 2:
        return nan
    rng = np.random.default_rng(seed)
    rs = []
    for _ in range(splits):
        perm = rng.permutation(n)
        a, b = values[perm[: n // 2]], values[perm[n // 2:]]
        with np.errstate(invalid="ignore"), _quiet():
            ma, mb = np.nanmean(a, 0), np.nanmean(b, 0)
        ok = np.isfinite(ma) & np.isfinite(mb)
        rs.append(pearson(ma[ok], mb[ok]))
    rs = np.array(rs)
    rs = rs[np.isfinite(rs)]
    if not len(rs):
        return nan
    sb = 2 * rs / (1 + rs)
    return {"reliability": float(sb.mean()), "low": float(np.quantile(sb, 0.025)), "high": float(np.quantile(sb, 0.975)),
            "r_half": float(rs.mean()), "splits": int(len(rs)), "participants": int(n)}


class _quiet:
    """Silence numpy's 'mean of empty slice' warning (a cell no one in a half answered)."""

    def __enter__(self):
        import warnings

        self._w = warnings.catch_warnings()
        self._w.__enter__()
        warnings.simplefilter("ignore", RuntimeWarning)

    def __exit__(self, *exc):
        return self._w.__exit__(*exc)


def exclusions(df, pre_steps: Mapping[str, int], threshold: float = EXCLUDE_THRESHOLD):
    """The exclusion rule (see the module's docstring) as a table, one row per participant:
    ``participant, answers, pre_action_answers, mean_abs_dev`` (mean ``|p_apple - 0.5|`` over the
    pre-action answers; NaN if none), ``rule_excludes`` (the rule's verdict), ``excluded`` (whether
    the participant is left out: the verdict, unless the caller turns the rule off) and ``reason``."""
    import pandas as pd

    pre = df["step"].to_numpy() < df["episode"].map(pre_steps).to_numpy()
    dev = np.abs(df["p_apple"].to_numpy() - 0.5)
    rows = []
    for pid, idx in df.groupby("participant", sort=True).indices.items():
        m = pre[idx]
        k = int(m.sum())
        d = float(dev[idx][m].mean()) if k else float("nan")
        bad = bool(k and d > threshold)
        if not k:
            reason = "kept: no answer before the observer sees an action, so the rule cannot judge"
        elif bad:
            reason = (f"excluded: mean |p - 0.5| = {d:.3f} > {threshold:g} over {k} answers given before the observer "
                      "sees any action (the ideal answer there is 0.5)")
        else:
            reason = f"kept: mean |p - 0.5| = {d:.3f} <= {threshold:g} over {k} pre-action answers"
        rows.append({"participant": pid, "answers": int(len(idx)), "pre_action_answers": k, "mean_abs_dev": d,
                     "rule_excludes": bad, "excluded": bad, "reason": reason})
    return pd.DataFrame(rows, columns=["participant", "answers", "pre_action_answers", "mean_abs_dev", "rule_excludes",
                                       "excluded", "reason"])


# ---------------------------------------------------------------------- grouping and tables
def _groups(df) -> list[tuple[str, str | None, np.ndarray]]:
    """(type, episode, row mask): pooled ("all", None), per type (type, None), per episode."""
    out = [("all", None, np.ones(len(df), dtype=bool))]
    types = df["type"].to_numpy()
    eps = df["episode"].to_numpy()
    for t in sorted(set(types)):
        out.append((t, None, types == t))
    for t in sorted(set(types)):
        for e in sorted(set(eps[types == t])):
            out.append((t, e, eps == e))
    return out


def _rows_for(variant: Variant, pred: np.ndarray, df, pid: np.ndarray, counts: np.ndarray, data: str,
              settings: str) -> list[dict[str, Any]]:
    y = df["p_apple"].to_numpy()
    rows = []
    for typ, ep, m in _groups(df):
        r = pearson(pred[m], y[m])
        lo, hi = bootstrap_r(pred[m], y[m], pid[m], counts) if math.isfinite(r) else (float("nan"), float("nan"))
        rows.append({"model": variant.model, "belief": variant.belief, "type": typ, "episode": ep,
                     "r": _num(r), "ci_low": _num(lo), "ci_high": _num(hi), "n": int(m.sum()),
                     "participants": int(len(set(pid[m]))), "mse": _num(float(np.mean((pred[m] - y[m]) ** 2))),
                     "settings": settings, "data": data})
    return rows


def _num(x: float):
    """A float for JSON, ``None`` for NaN."""
    return None if x is None or not math.isfinite(x) else float(x)


def _mean_curve_r(pred: np.ndarray, df) -> float:
    """r between the model and the people's mean answer per episode-step."""
    g = df.assign(_m=pred).groupby(["episode", "step"])
    return pearson(g["_m"].mean().to_numpy(), g["p_apple"].mean().to_numpy())


def _per_participant(variants, preds: dict, df):
    """One row per (participant, variant): Pearson r and mean squared difference over the
    participant's answers (all episodes pooled; default settings)."""
    import pandas as pd

    y = df["p_apple"].to_numpy()
    rows = []
    for pid, idx in df.groupby("participant", sort=True).indices.items():
        for v in variants:
            x = preds[v][idx]
            rows.append({"participant": pid, "model": v.model, "belief": v.belief, "r": pearson(x, y[idx]),
                         "n": int(len(idx)), "mse": float(np.mean((x - y[idx]) ** 2))})
    return pd.DataFrame(rows, columns=["participant", "model", "belief", "r", "n", "mse"])


def _ranking(variants, preds: dict, rows: list[dict], df, ses: dict | None = None) -> list[dict[str, Any]]:
    """Variants by pooled r (best first); variants whose curves are identical at every judged step
    share a rank and name each other."""
    pooled = {(r["model"], r["belief"]): r for r in rows if r["type"] == "all"}
    order = sorted(variants, key=lambda v: -(pooled[(v.model, v.belief)]["r"] if pooled[(v.model, v.belief)]["r"]
                                               is not None else -2.0))
    out, rank = [], 0
    for i, v in enumerate(order):
        same = [w.label for w in variants if w != v and float(np.abs(preds[w] - preds[v]).max()) < IDENTICAL]
        if i == 0 or not any(float(np.abs(preds[w] - preds[v]).max()) < IDENTICAL for w in order[:i]):
            rank = i + 1
        p = pooled[(v.model, v.belief)]
        out.append({"rank": rank, "model": v.model, "belief": v.belief, "label": v.label, "r": p["r"],
                    "ci_low": p["ci_low"], "ci_high": p["ci_high"], "n": p["n"], "mse": p["mse"],
                    "r_mean_curve": _num(_mean_curve_r(preds[v], df)),
                    "max_mc_se": _num(float(np.nanmax(ses[v]))) if ses is not None and len(ses[v]) else None,
                    "identical_to": same})
    return out


# ---------------------------------------------------------------------- fitting
def parse_grid(items: Sequence[str] | Mapping[str, Sequence[float]] | None) -> dict[str, tuple[float, ...]]:
    """A fit grid from ``["rationality=0.5,1,2", "p_detect=0.6,0.8"]`` (or a mapping); parameters
    not named keep their default value. ``None`` gives :data:`DEFAULT_GRID`."""
    if items is None:
        return dict(DEFAULT_GRID)
    if isinstance(items, Mapping):
        pairs = [(k, list(v)) for k, v in items.items()]
    else:
        pairs = []
        for it in items:
            name, eq, vals = str(it).partition("=")
            if not eq:
                raise InputError("--grid", it, "write NAME=V1,V2,... e.g. rationality=0.5,1,2,4")
            try:
                pairs.append((name.strip(), [float(v) for v in vals.split(",") if v.strip()]))
            except ValueError:
                raise InputError("--grid", it, "the values must be numbers separated by commas, e.g. rationality=0.5,1,2") from None
    grid = {}
    for name, vals in pairs:
        if name not in FIT_PARAMS:
            raise InputError("--grid", name, f"unknown setting; the fit can search {', '.join(FIT_PARAMS)}")
        lo, hi = FIT_PARAMS[name]
        if not vals or any(not (math.isfinite(v) and lo <= v <= hi) for v in vals):
            raise InputError(f"--grid {name}", vals, f"give at least one value, each from {lo:g} to {hi:g}")
        if name == "prior_apple" and any(v in (0.0, 1.0) for v in vals):
            raise InputError(f"--grid {name}", vals, "a prior of 0 or 1 leaves nothing to infer; use values inside (0, 1)")
        grid[name] = tuple(dict.fromkeys(float(v) for v in vals))
    return grid


def grid_points(grid: Mapping[str, Sequence[float]], base: Settings, belief: str) -> list[Settings]:
    """The grid's settings for a variant of ``belief`` (``p_detect``, ``q_away`` dropped for
    deterministic beliefs, where they do not enter), without duplicates."""
    names = [n for n in grid if belief == "probabilistic" or n not in ("p_detect", "q_away")]
    pts, seen = [], set()
    for combo in itertools.product(*(grid[n] for n in names)):
        s = Settings(**{**vars(base), **dict(zip(names, combo))})
        if s.key(belief) not in seen:
            seen.add(s.key(belief))
            pts.append(s)
    return pts


def _predictions(cache: PosteriorCache, variant: Variant, settings: Settings, df) -> tuple[np.ndarray, np.ndarray]:
    """The variant's P(apple) and its Monte Carlo s.e. at every judged (episode, step)."""
    pred, se = np.empty(len(df)), np.empty(len(df))
    for name, idx in df.groupby("episode").indices.items():
        post = cache.get(variant, settings, name)
        steps = df["step"].to_numpy()[idx]
        pred[idx] = post.p_apple[steps]
        se[idx] = np.nan_to_num(np.asarray(post.mc_se, dtype=float), nan=0.0)[steps]
    return pred, se


def fit_loeo(cache: PosteriorCache, variant: Variant, df, grid: Mapping[str, Sequence[float]], *,
             base: Settings = Settings(), score: str = "mse", progress: bool = False) -> dict[str, Any]:
    """Leave-one-episode-out fit of ``variant``'s settings on ``grid`` (see the module's docstring).
    Returns ``pred`` (the held-out prediction of every row), ``folds`` (per held-out episode: the
    chosen settings and the training score) and ``points`` (the grid)."""
    from tqdm.auto import tqdm

    if score not in ("mse", "r"):
        raise InputError("fit_score", score, "use mse (mean squared difference) or r (pooled Pearson r)")
    pts = grid_points(grid, base, variant.belief)
    y = df["p_apple"].to_numpy()
    eps = df["episode"].to_numpy()
    names = sorted(set(eps))
    if len(names) < 2:
        raise InputError("--fit", "on", "leave-one-episode-out fitting needs judgments on at least two episodes")
    preds = []
    for s in tqdm(pts, desc=f"fit {variant.label}", unit="point", disable=not progress, leave=False):
        preds.append(_predictions(cache, variant, s, df)[0])
    held = np.empty(len(df))
    folds = []
    for name in names:
        train = eps != name
        scores = []
        for p in preds:
            if score == "mse":
                scores.append(float(np.mean((p[train] - y[train]) ** 2)))
            else:
                r = pearson(p[train], y[train])
                scores.append(-r if math.isfinite(r) else math.inf)
        best = int(np.argmin(scores))  # the first of equal scores: the grid's order breaks ties
        held[~train] = preds[best][~train]
        folds.append({"held_out": name, "settings": {k: getattr(pts[best], k) for k in vars(pts[best])
                                                     if variant.belief == "probabilistic" or k not in ("p_detect", "q_away")},
                      "train_score": scores[best] if score == "mse" else -scores[best], "score": score})
    return {"pred": held, "folds": folds, "points": [s.text(variant.belief) for s in pts]}


# ---------------------------------------------------------------------- the run
def compare(judgments, out: str | os.PathLike | None = "comparison", **kwargs) -> dict[str, Any]:
    """Compare judgments (a CSV path or a DataFrame) with every model variant; with ``out``, write
    the folder (staged beside it and swapped in whole: an interrupted run leaves an earlier
    comparison as it was). Keyword arguments are :func:`compare_into`'s."""
    if out is None:
        return compare_into(judgments, None, **kwargs)
    from ..output import check_folder_writable, output_folder

    check_folder_writable(out, "--out", known=COMPARISON_FILES)
    with output_folder(out, "--out", known=COMPARISON_FILES) as stage:
        res = compare_into(judgments, stage, **kwargs)
    return {**res, "out": str(out)}


def compare_into(judgments, out: str | os.PathLike | None, *, episodes: Mapping[str, Any] | None = None,
                 variants: Sequence[Variant] = VARIANTS, settings: Settings = Settings(), likelihood="pi_meta",
                 particles: int = COMPARE_PARTICLES, seed: int = 0, exclude: bool = True,
                 exclude_threshold: float = EXCLUDE_THRESHOLD, bootstrap: int = 1000, splits: int = 200,
                 fit: bool = False, grid=None, fit_score: str = "mse", figures: bool = True,
                 progress: bool = True, cache: PosteriorCache | None = None) -> dict[str, Any]:
    """The comparison (see the module's docstring), written file by file into the existing folder
    ``out`` (or nothing written with ``out=None``). Returns ``summary`` (the rows of
    ``summary.json``), ``ranking`` (and ``ranking_fitted`` with ``fit``), ``exclusions`` and
    ``per_participant`` (DataFrames), ``reliability``, ``fit``, ``data`` (:func:`data_label`), ``aligned`` (the
    judgments beside every variant's P(apple)) and ``wall_time_s``."""
    from tqdm.auto import tqdm

    from .._checks import real, whole

    t0 = time.perf_counter()
    bootstrap = whole("bootstrap", bootstrap, "a whole number of bootstrap resamples from 10 to 1,000,000", lo=10,
                      hi=1_000_000)
    splits = whole("splits", splits, "a whole number of random splits from 1 to 1,000,000", lo=1, hi=1_000_000)
    seed = whole("seed", seed, "a whole number >= 0", lo=0)
    exclude_threshold = real("exclude_threshold", exclude_threshold, "a number from 0 to 0.5", lo=0.0, hi=0.5)
    variants = list(dict.fromkeys(variants))
    if not variants:
        raise InputError("variants", variants, "at least one model variant, e.g. publicself/deterministic")
    grid = parse_grid(grid) if fit else None
    eps = default_episodes() if episodes is None else dict(episodes)
    cache = cache or PosteriorCache(eps, likelihood=likelihood, particles=particles, seed=seed)
    raw = read_judgments(judgments, eps)
    label = data_label(raw)
    used = sorted(set(raw["episode"]))
    pre = {name: pre_action_steps(cache, name) for name in used}
    excl = exclusions(raw, pre, exclude_threshold)
    if exclude:
        gone = set(excl.loc[excl["excluded"], "participant"])
        df = raw[~raw["participant"].isin(gone)].reset_index(drop=True)
        if not len(df):
            raise InputError("judgments", str(judgments) if not hasattr(judgments, "columns") else "table",
                             f"every participant ({len(excl)}) was excluded by the exclusion rule (mean |p - 0.5| > "
                             f"{exclude_threshold:g} before the observer sees any action); look at exclusions, or "
                             "turn the rule off with --no-exclude")
    else:
        df = raw.reset_index(drop=True)
        verdict = np.where(excl["excluded"], "would have been excluded", "would have been kept")
        excl["reason"] = [f"kept: the exclusion rule is off (--no-exclude); it {w}: {r.split(': ', 1)[1]}"
                          for w, r in zip(verdict, excl["reason"])]
        excl["excluded"] = False
    participants = sorted(set(df["participant"]))
    pid = df["participant"].map({p: i for i, p in enumerate(participants)}).to_numpy()
    counts = bootstrap_counts(len(participants), bootstrap, seed)
    # posteriors at the default settings
    preds, ses = {}, {}
    tasks = [(v, n) for v in variants for n in used]
    for v, n in tqdm(tasks, desc="compare: posteriors", unit="run", disable=not progress):
        cache.get(v, settings, n)
    for v in variants:
        preds[v], ses[v] = _predictions(cache, v, settings, df)
    # the sampler checked against a second seed (its s.e. can understate its error)
    seed_checks = {}
    for v in variants:
        for n in used:
            chk = cache.seed_check(v, settings, n)
            if chk is None:
                continue
            seed_checks[f"{v.key}:{n}"] = chk
            if chk["z"] > 3 and chk["max_diff"] > 0.05:
                cache.notes.append(f"{v.label} on {n}: SIS seeds {cache.seed} and {cache.seed + 1} differ by "
                                   f"{chk['max_diff']:.3f} in P(apple) at step {chk['step']}, {chk['z']:.1f} times "
                                   "their reported s.e.; the s.e. understates the error there: rerun with more "
                                   "--particles before reading this variant on this episode")
    summary = []
    for v in variants:
        summary += _rows_for(v, preds[v], df, pid, counts, label["data"], "default")
    ranking = _ranking(variants, preds, summary, df, ses)
    # the people's reliability
    cells = df.pivot_table(index="participant", columns=["episode", "step"], values="p_apple", aggfunc="first")
    rel = {"all": split_half(cells.to_numpy(), splits=splits, seed=seed)}
    for typ in sorted(set(df["type"])):
        cols = [c for c in cells.columns if episode_type(eps[c[0]]) == typ]
        rel[typ] = split_half(cells[cols].to_numpy(), splits=splits, seed=seed)
    # the fit
    fit_res, ranking_fit = None, None
    if fit:
        fit_res = {"grid": {k: list(v) for k, v in grid.items()}, "score": fit_score, "variants": {}}
        held = {}
        for v in tqdm(variants, desc="compare: fit", unit="variant", disable=not progress):
            f = fit_loeo(cache, v, df, grid, base=settings, score=fit_score, progress=progress)
            held[v] = f["pred"]
            rows = _rows_for(v, f["pred"], df, pid, counts, label["data"], "held-out fit")
            summary += rows
            fit_res["variants"][v.key] = {"label": v.label, "folds": f["folds"], "points": f["points"],
                                          "held_out": [r for r in rows if r["type"] == "all"][0]}
        ranking_fit = _ranking(variants, held, [r for r in summary if r["settings"] == "held-out fit"], df)
        fit_res["ranking"] = ranking_fit
    per_participant = _per_participant(variants, preds, df)
    aligned = df.drop(columns=["line"]).copy()
    for v in variants:
        aligned[f"{v.key}:p_apple"] = preds[v]
        aligned[f"{v.key}:se"] = ses[v]
    res = {"summary": summary, "ranking": ranking, "ranking_fitted": ranking_fit, "exclusions": excl,
           "per_participant": per_participant,
           "excluded": sorted(excl.loc[excl["excluded"], "participant"]), "reliability": rel, "fit": fit_res,
           "data": label, "aligned": aligned, "notes": list(cache.notes), "pre_action_steps": pre,
           "seed_checks": seed_checks,
           "settings": settings, "variants": [v.key for v in variants], "exclude": exclude,
           "exclude_threshold": exclude_threshold, "bootstrap": bootstrap, "splits": splits, "seed": seed,
           "particles": cache.particles, "likelihood": repr(cache.likelihood)}
    res["wall_time_s"] = time.perf_counter() - t0
    if out is not None:
        _write(Path(out), res, df, eps, cache, variants, settings, figures)
    res["wall_time_s"] = time.perf_counter() - t0
    return res


# ---------------------------------------------------------------------- writing
def _write(out: Path, res, df, eps, cache, variants, settings, figures: bool) -> None:
    import pandas as pd

    from ..output import write_json, write_text

    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "summary.json", res["summary"])
    rank = pd.DataFrame(res["ranking"])
    rank["identical_to"] = rank["identical_to"].map("; ".join)
    rank.insert(0, "data", res["data"]["data"])
    write_text(out / "ranking.csv", rank.to_csv(index=False, float_format="%.6g"))
    write_text(out / "aligned.csv", res["aligned"].to_csv(index=False, float_format="%.6g"))
    write_text(out / "exclusions.csv", res["exclusions"].to_csv(index=False, float_format="%.6g"))
    write_text(out / "participants.csv", res["per_participant"].assign(data=res["data"]["data"]).to_csv(
        index=False, float_format="%.6g"))
    write_json(out / "reliability.json", {"data": res["data"]["data"], **res["reliability"]})
    if res["fit"] is not None:
        write_json(out / "fit.json", {"data": res["data"]["data"], **res["fit"]})
    figs = []
    if figures:
        (out / "figures").mkdir(exist_ok=True)
        tag = " (SYNTHETIC participants, not human data)" if res["data"]["data"] == "synthetic" else \
            "" if res["data"]["data"] == "experiment" else f" (data: {res['data']['data']})"
        _scatter(df, res["aligned"], variants, out / "figures" / "scatter.png", tag)
        figs.append(("Model against answers, each dot one participant-step (the paper's figure 8; default settings)",
                     "figures/scatter.png"))
        for name in sorted(set(df["episode"])):
            _steps_figure(name, eps[name], df, cache, variants, settings, out / "figures" / f"steps_{name}.png", tag)
            figs.append((f"{name}: mean and SD of the answers per step against the model curves (default settings)",
                         f"figures/steps_{name}.png"))
        _ranking_figure(res, out / "figures" / "ranking.png", tag)
        figs.append(("Ranking", "figures/ranking.png"))
    text = _report(res, df, figs)
    write_text(out / "report.md", text)
    from ..paper.reproduce import _to_html

    title = "Model comparison" + (" (SYNTHETIC participants)" if res["data"]["data"] == "synthetic" else "")
    write_text(out / "report.html", _to_html(text).replace("<title>Reproduction</title>", f"<title>{title}</title>"))


def _f(x, nd: int = 3) -> str:
    return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{nd}f}"


def _grid_text(grid) -> str:
    return ", ".join(k + " in {" + ", ".join(f"{x:g}" for x in v) + "}" for k, v in grid.items())


def _report(res, df, figs) -> str:
    lab = res["data"]
    syn = lab["data"] == "synthetic"
    s = res["settings"]
    title = "# Model comparison" + (" on SYNTHETIC participants (not human data)" if syn else "")
    md = [title, ""]
    if syn:
        md += ["**These judgments are synthetic**: every row of the input is labelled `source = synthetic` (drawn "
               "from a model by `ppl_publicself.study.synthetic`). Nothing here is evidence about people.", ""]
    elif lab["data"] == "mixed":
        md += [f"**Mixed sources**: {lab['text']}.", ""]
    md += [f"Data: {lab['text']}; {len(set(df['participant']))} participants analysed, {len(df)} answers on "
           f"{len(set(df['episode']))} episodes.",
           "",
           f"Models at rationality {s.rationality:g}, prior P(apple) {s.prior_apple:g}, p_detect {s.p_detect:g}, "
           f"q_away {s.q_away:g} (likelihood {res['likelihood']}); deterministic beliefs exact, probabilistic ones by "
           f"SIS with {res['particles']} particles (seed {res['seed']}). Pearson r over participant-steps, 95% "
           f"percentile bootstrap intervals over participants ({res['bootstrap']} resamples, seed {res['seed']}). "
           f"Wall time {res['wall_time_s']:.0f} s.", ""]
    md += ["## Ranking (default settings)", "",
           "By pooled r over every participant-step. `r (mean curve)` is r with the people's mean answer per "
           "episode-step, to be read against the split-half reliability below (its noise ceiling). Variants with "
           "identical curves share a rank.", "",
           "| rank | model | r | 95% CI | n | mean sq. error | r (mean curve) | max MC s.e. | identical curve |",
           "|---|---|---|---|---|---|---|---|---|"]
    for r in res["ranking"]:
        md.append(f"| {r['rank']} | {r['label']} | {_f(r['r'])} | {_f(r['ci_low'])} .. {_f(r['ci_high'])} | {r['n']} | "
                  f"{_f(r['mse'], 4)} | {_f(r['r_mean_curve'])} | {_f(r['max_mc_se'], 4)} | "
                  f"{', '.join(r['identical_to']) or '-'} |")
    ident = [r for r in res["ranking"] if r["identical_to"]]
    if ident:
        md += ["", "Identical curves are an identity of the models, not a finding: with the observer's assumed cone "
                   "equal to the true one, deterministic PublicSelf and BToM attribute the same knowledge."]
    rel = res["reliability"]
    md += ["", "## Reliability of the people (noise ceiling)", "",
           f"Split-half reliability of the mean curve: random halves of the participants ({res['splits']} splits, "
           "seed as above), r between the halves' mean answers per episode-step, Spearman-Brown corrected.", "",
           "| episodes | reliability | 2.5% .. 97.5% over splits | uncorrected half r | participants |", "|---|---|---|---|---|"]
    for k, v in rel.items():
        md.append(f"| {k} | {_f(v['reliability'])} | {_f(v['low'])} .. {_f(v['high'])} | {_f(v['r_half'])} | "
                  f"{v['participants']} |")
    md += ["", "## Pearson r per episode type and per episode (default settings)", "",
           "| model | type | episode | r | 95% CI | n |", "|---|---|---|---|---|---|"]
    for r in res["summary"]:
        if r["settings"] == "default" and r["type"] != "all":
            md.append(f"| {_LABELS.get(r['model'], r['model'])} ({r['belief']}) | {r['type']} | {r['episode'] or '(all)'} | "
                      f"{_f(r['r'])} | {_f(r['ci_low'])} .. {_f(r['ci_high'])} | {r['n']} |")
    md += ["", "r is n/a where the model's curve is constant over the group (e.g. even odds throughout a blind "
               "episode): a correlation is undefined there. Where a curve barely moves (an episode whose P(apple) "
               "stays near 0 or 1 throughout) r is small whatever the fit, for want of variance to correlate; the mean "
               "squared error of the ranking, and the pooled r, do not have that weakness."]
    if res["fit"] is not None:
        fr = res["fit"]
        md += ["", "## Fitted settings, held out (leave one episode out)", "",
               f"Grid: {_grid_text(fr['grid'])}; "
               f"score: {'mean squared error' if fr['score'] == 'mse' else 'pooled r'} on the other episodes. Every "
               "figure below is for episodes the settings were not chosen on.", "",
               "| rank | model | held-out r | 95% CI | held-out mean sq. error | settings chosen per held-out episode |",
               "|---|---|---|---|---|---|"]
        for r in fr["ranking"]:
            v = fr["variants"][f"{r['model']}/{r['belief']}"]
            texts = [", ".join(f"{k} {f['settings'][k]:g}" for k in fr["grid"] if k in f["settings"]) for f in v["folds"]]
            chosen = f"every fold: {texts[0]}" if len(set(texts)) == 1 else \
                "; ".join(f"{f['held_out']}: {t}" for f, t in zip(v["folds"], texts))
            md.append(f"| {r['rank']} | {r['label']} | {_f(r['r'])} | {_f(r['ci_low'])} .. {_f(r['ci_high'])} | "
                      f"{_f(r['mse'], 4)} | {chosen} |")
        md += ["", "| model | type | episode | held-out r | 95% CI | n |", "|---|---|---|---|---|---|"]
        for r in res["summary"]:
            if r["settings"] == "held-out fit" and r["type"] != "all":
                md.append(f"| {_LABELS.get(r['model'], r['model'])} ({r['belief']}) | {r['type']} | "
                          f"{r['episode'] or '(all)'} | {_f(r['r'])} | {_f(r['ci_low'])} .. {_f(r['ci_high'])} | {r['n']} |")
    pp = res["per_participant"]
    if len(pp):
        labels = {(v.split("/")[0], v.split("/")[1]): Variant(*v.split("/")).label for v in res["variants"]}
        md += ["", "## Each participant (default settings)", "",
               "Pearson r of each analysed participant's answers (all episodes pooled) against each variant.", "",
               "| participant | " + " | ".join(labels.values()) + " |", "|---|" + "---|" * len(labels)]
        table = pp.pivot(index="participant", columns=["model", "belief"], values="r")
        for pid, row in table.iterrows():
            md.append(f"| {pid} | " + " | ".join(_f(row[k]) for k in labels) + " |")
    ex = res["exclusions"]
    md += ["", "## Exclusions", "",
           (f"The exclusion rule is **on**: a participant whose mean |p - 0.5| over the answers given before the "
            f"observer sees any action exceeds {res['exclude_threshold']:g} is excluded (the ideal answer there is "
            "0.5; the paper excluded two participants who read the intention from the spawn point). "
            if res["exclude"] else "The exclusion rule is **off** (`--no-exclude`); what it would have done is shown. ")
           + "Pre-action steps per episode: " + ", ".join(f"{k} 0..{v - 1}" if v else f"{k} none"
                                                          for k, v in res["pre_action_steps"].items()) + ".",
           "", f"Excluded: {', '.join(res['excluded']) or 'nobody'}.", "",
           "| participant | answers | pre-action answers | mean abs(p - 0.5) there | verdict |", "|---|---|---|---|---|"]
    for _, r in ex.iterrows():
        md.append(f"| {r['participant']} | {r['answers']} | {r['pre_action_answers']} | {_f(r['mean_abs_dev'])} | {r['reason']} |")
    if res["notes"]:
        md += ["", "## Notes", ""] + [f"* {n}" for n in res["notes"]]
    if figs:
        md += ["", "## Figures", ""]
        for cap, path in figs:
            md += [f"### {cap}", "", f"![{cap}]({path})", ""]
    return "\n".join(md)


def _mpl():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


_COLORS = {"publicself/deterministic": "tab:red", "publicself/probabilistic": "tab:orange",
           "btom/deterministic": "tab:blue", "btom/probabilistic": "tab:cyan",
           "privateself/deterministic": "tab:gray", "privateself/probabilistic": "tab:olive"}


def _scatter(df, aligned, variants, path: Path, tag: str) -> None:
    from ..world.render import save_figure

    plt = _mpl()
    types = sorted(set(df["type"]))
    fig, axes = plt.subplots(len(variants), len(types), figsize=(3.0 * len(types), 2.6 * len(variants)),
                             squeeze=False, sharex=True, sharey=True)
    y = df["p_apple"].to_numpy()
    for i, v in enumerate(variants):
        x = aligned[f"{v.key}:p_apple"].to_numpy()
        for j, t in enumerate(types):
            ax = axes[i, j]
            m = df["type"].to_numpy() == t
            ax.scatter(x[m], y[m], s=6, alpha=0.3, color=_COLORS.get(v.key, "k"), lw=0)
            ax.plot([0, 1], [0, 1], color="0.6", lw=0.6)
            r = pearson(x[m], y[m])
            ax.set_title(f"{v.label}, {t}: r = {_f(r, 2)}", fontsize=8)
            if i == len(variants) - 1:
                ax.set_xlabel("model P(apple)", fontsize=8)
            if j == 0:
                ax.set_ylabel("answer P(apple)", fontsize=8)
    fig.suptitle("Model against answers, one dot per participant-step" + tag, fontsize=10)
    fig.tight_layout()
    save_figure(fig, path, dpi=90)


def _steps_figure(name, ep, df, cache, variants, settings, path: Path, tag: str) -> None:
    from ..world.render import save_figure

    plt = _mpl()
    fig, ax = plt.subplots(figsize=(8, 4))
    d = df[df["episode"] == name]
    g = d.groupby("step")["p_apple"]
    mean, sd, n = g.mean(), g.std(ddof=1).fillna(0.0), g.size()
    ax.errorbar(mean.index, mean.to_numpy(), yerr=sd.to_numpy(), fmt="o", color="k", ms=4, capsize=2, lw=0.8,
                label=f"answers: mean +/- SD ({n.max()} participants)")
    drawn = {}
    for v in variants:
        post = cache.get(v, settings, name)
        p = post.p_apple
        se = np.nan_to_num(np.asarray(post.mc_se, dtype=float), nan=0.0)
        c = _COLORS.get(v.key, None)
        twin = [w.label for w in drawn if np.array_equal(drawn[w], p) or float(np.abs(drawn[w] - p).max()) < IDENTICAL]
        drawn[v] = p
        ax.plot(post.t, p, color=c, lw=1.5 if v.belief == "deterministic" else 1.1,
                ls="-" if v.belief == "deterministic" else "--",
                label=v.label + (f" (= {twin[0]}, drawn under it)" if twin else ""), zorder=2 if twin else 3)
        if (se > 0).any():
            ax.fill_between(post.t, np.clip(p - 3 * se, 0, 1), np.clip(p + 3 * se, 0, 1), color=c, alpha=0.15, lw=0)
    seen = np.asarray(cache.get(Variant("btom", "deterministic"), Settings(), name).action_observed, dtype=bool)
    for t in np.flatnonzero(~seen):
        ax.axvspan(t - 0.5, t + 0.5, color="0.92", lw=0, zorder=0)
    ax.axhline(0.5, color="0.5", lw=0.5)
    ax.set(xlabel="step t (grey: the observer does not see the action)", ylabel="P(apple)", ylim=(-0.03, 1.03))
    ax.set_title(f"{name} ({episode_type(ep)}, actor {ep.policy}, target {ep.target}){tag}", fontsize=9)
    ax.legend(fontsize=7, ncol=2, loc="best")
    fig.tight_layout()
    save_figure(fig, path, dpi=100)


def _ranking_figure(res, path: Path, tag: str) -> None:
    from ..world.render import save_figure

    plt = _mpl()
    rows = res["ranking"]
    fig, ax = plt.subplots(figsize=(7, 0.5 * len(rows) + 1.5))
    ys = np.arange(len(rows))[::-1]
    for y, r in zip(ys, rows):
        c = _COLORS.get(f"{r['model']}/{r['belief']}", "k")
        if r["r"] is not None:
            ax.plot([r["r"]], [y], "o", color=c)
            if r["ci_low"] is not None:
                ax.plot([r["ci_low"], r["ci_high"]], [y, y], color=c, lw=2)
        if r["r_mean_curve"] is not None:
            ax.plot([r["r_mean_curve"]], [y], "x", color=c)
    rel = res["reliability"]["all"]["reliability"]
    if math.isfinite(rel):
        ax.axvline(rel, color="k", ls=":", lw=1)
        ax.text(rel, ys[0] + 0.35, f" split-half reliability {rel:.3f}\n (ceiling of the x marks)", fontsize=7,
                ha="right" if rel > 0.5 else "left", va="bottom")
        ax.set_ylim(-0.6, ys[0] + 1.2)
    ax.set_yticks(ys, [f"{r['rank']}. {r['label']}" for r in rows], fontsize=8)
    ax.set_xlabel("Pearson r: o participant-steps (95% CI), x the mean curve")
    ax.set_title("Model variants ranked by pooled r" + tag, fontsize=9)
    fig.tight_layout()
    save_figure(fig, path, dpi=100)
