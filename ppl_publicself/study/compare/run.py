"""The comparison run: everything above, in order, into a folder swapped in whole."""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any, Mapping, Sequence

from ...errors import InputError
from .cache import COMPARE_PARTICLES, PosteriorCache, predictions
from .episodes import default_episodes, episode_type
from .exclusion import (EXCLUDE_THRESHOLD, RULES, SPEED_RT_MS, apply_exclusions, exclusions, pre_action_steps,
                        read_sessions)
from .fit import fit_loeo, parse_grid
from .reading import data_label, read_judgments
from .report import write_comparison
from .statistics import bootstrap_counts, split_half
from .tables import MIN_PARTICIPANTS_CI, per_participant, ranking, rows_for
from .variants import VARIANTS, Settings, Variant

__all__ = ["compare", "compare_into", "COMPARISON_FILES"]

#: what a comparison folder holds; an earlier one with only these entries may be replaced whole
COMPARISON_FILES = ("report.md", "report.html", "summary.json", "ranking.csv", "aligned.csv", "exclusions.csv",
                    "participants.csv", "reliability.json", "fit.json", "figures")


def compare(judgments, out: str | os.PathLike | None = "comparison", **kwargs) -> dict[str, Any]:
    """Compare judgments (a CSV path or a DataFrame) with every model variant; with ``out``, write
    the folder (staged beside it and swapped in whole: an interrupted run leaves an earlier
    comparison as it was). Keyword arguments are :func:`compare_into`'s."""
    if out is None:
        return compare_into(judgments, None, **kwargs)
    from ...output import check_folder_writable, output_folder

    check_folder_writable(out, "--out", known=COMPARISON_FILES)
    with output_folder(out, "--out", known=COMPARISON_FILES) as stage:
        res = compare_into(judgments, stage, **kwargs)
    return {**res, "out": str(out)}


def compare_into(judgments, out: str | os.PathLike | None, *, episodes: Mapping[str, Any] | None = None,
                 variants: Sequence[Variant] = VARIANTS, settings: Settings = Settings(), likelihood="pi_meta",
                 particles: int = COMPARE_PARTICLES, seed: int = 0, exclude: bool = True,
                 exclude_threshold: float = EXCLUDE_THRESHOLD, bootstrap: int = 1000, splits: int = 200,
                 fit: bool = False, grid=None, fit_score: str = "mse", figures: bool = True,
                 progress: bool = True, cache: PosteriorCache | None = None, workers: int | None = None,
                 scheduler: str | None = None, client=None, sessions=None,
                 min_rt_ms: float = SPEED_RT_MS) -> dict[str, Any]:
    """The comparison (see :mod:`ppl_publicself.study.compare`), written file by file into the existing folder
    ``out`` (or nothing written with ``out=None``). Returns ``summary`` (the rows of
    ``summary.json``), ``ranking`` (and ``ranking_fitted`` with ``fit``), ``exclusions`` and
    ``per_participant`` (DataFrames), ``reliability``, ``fit``, ``data`` (:func:`data_label`), ``aligned`` (the
    judgments beside every variant's P(apple)) and ``wall_time_s``. ``workers`` (a local Dask
    cluster of that many processes), ``scheduler`` (an existing one) or ``client`` compute the
    posteriors in parallel (:mod:`ppl_publicself.parallel`); the results do not depend on it."""
    from ...parallel import client_for

    with client_for(workers, scheduler, client, quiet=not progress) as client:
        return _compare_into(judgments, out, episodes=episodes, variants=variants, settings=settings,
                             likelihood=likelihood, particles=particles, seed=seed, exclude=exclude,
                             exclude_threshold=exclude_threshold, bootstrap=bootstrap, splits=splits, fit=fit,
                             grid=grid, fit_score=fit_score, figures=figures, progress=progress, cache=cache,
                             client=client, sessions=sessions, min_rt_ms=min_rt_ms)


def _compare_into(judgments, out, *, episodes, variants, settings, likelihood, particles, seed, exclude,
                  exclude_threshold, bootstrap, splits, fit, grid, fit_score, figures, progress, cache, client,
                  sessions=None, min_rt_ms=SPEED_RT_MS):
    from ..._checks import real, whole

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
    min_rt_ms = real("min_rt_ms", min_rt_ms, "a reaction time in ms from 0 (the speeding rule off) to 60,000", lo=0.0,
                     hi=60_000.0)
    sess = read_sessions(sessions) if isinstance(sessions, (str, os.PathLike)) else sessions
    excl = exclusions(raw, pre, exclude_threshold, sessions=sess, min_rt_ms=min_rt_ms)
    df, excl = apply_exclusions(raw, excl, exclude, exclude_threshold,
                                str(judgments) if not hasattr(judgments, "columns") else "table")
    participants = sorted(set(df["participant"]))
    pid = df["participant"].map({p: i for i, p in enumerate(participants)}).to_numpy()
    counts = bootstrap_counts(len(participants), bootstrap, seed)
    notes = []
    if len(participants) < MIN_PARTICIPANTS_CI:
        notes.append(f"only {len(participants)} participant(s) after exclusions: no bootstrap intervals (they "
                           f"need at least {MIN_PARTICIPANTS_CI}; resampling fewer people gives intervals that look "
                           "precise and are not); the r values are given without them")
    # posteriors at the default settings
    preds, ses = {}, {}
    # every posterior at once (here or on the cluster): the default seed's, then the second seed's
    cache.fill([(v, settings, n) for v in variants for n in used] +
               [("seed+1", v, settings, n) for v in variants for n in used], client=client, progress=progress)
    for v in variants:
        preds[v], ses[v] = predictions(cache, v, settings, df)
    notes += _unresolved_notes(cache, variants, settings, df)
    seed_checks = _seed_checks(cache, variants, settings, used)
    summary = []
    for v in variants:
        summary += rows_for(v, preds[v], df, pid, counts, label["data"], "default")
    ranked = ranking(variants, preds, summary, df, ses)
    rel = _reliability(df, eps, splits, seed)
    fit_res = _fit_all(cache, variants, df, grid, settings, fit_score, pid, counts, label["data"], summary,
                       progress, client) if fit else None
    res = {"summary": summary, "ranking": ranked, "ranking_fitted": fit_res["ranking"] if fit else None,
           "exclusions": excl, "per_participant": per_participant(variants, preds, df),
           "excluded": sorted(excl.loc[excl["excluded"], "participant"]), "reliability": rel, "fit": fit_res,
           "data": label, "aligned": _aligned(df, variants, preds, ses), "notes": notes + list(cache.notes),
           "pre_action_steps": pre, "seed_checks": seed_checks,
           "settings": settings, "variants": [v.key for v in variants], "exclude": exclude,
           "exclude_threshold": exclude_threshold, "min_rt_ms": min_rt_ms,
           "excluded_by_rule": {r: int(excl["rules"].str.split(";").apply(lambda x, r=r: r in x).sum())
                                for r in RULES},
           "bootstrap": bootstrap, "splits": splits, "seed": seed,
           "particles": cache.particles, "likelihood": repr(cache.likelihood)}
    res["wall_time_s"] = time.perf_counter() - t0
    if out is not None:
        write_comparison(Path(out), res, df, eps, cache, variants, settings, figures)
    res["wall_time_s"] = time.perf_counter() - t0
    return res


def _unresolved_notes(cache: PosteriorCache, variants, settings: Settings, df) -> list[str]:
    """A note for every variant and episode whose posterior is unresolved at some judged step
    (:attr:`~ppl_publicself.inference.Posterior.unresolved_steps`: the sampler's error stayed above
    its target there, or the step follows such a step): the model's number there is not decided,
    and its agreement with people there is not evidence either way."""
    out = []
    for v in variants:
        for name, idx in sorted(df.groupby("episode").indices.items()):
            post = cache.get(v, settings, name)
            judged = sorted(set(int(t) for t in df["step"].to_numpy()[idx]))
            bad = [t for t in judged if post.unresolved_steps[t]]
            if bad:
                out.append(f"{v.label} on {name}: the model's answer is unresolved at {len(bad)} of {len(judged)} "
                           f"judged steps (t = {', '.join(map(str, bad))}): its Monte Carlo error stays above the "
                           "sampler's target there (or follows such a step), so it is not decided; rerun with more "
                           "--particles before reading this variant on those steps")
    return out


def _seed_checks(cache: PosteriorCache, variants, settings: Settings, used) -> dict[str, dict]:
    """The sampler checked against a second seed (its s.e. can understate its error): every
    probabilistic variant on every episode; a note in ``cache.notes`` where the seeds disagree."""
    checks = {}
    for v in variants:
        for n in used:
            chk = cache.seed_check(v, settings, n)
            if chk is None:
                continue
            checks[f"{v.key}:{n}"] = chk
            if chk["disagree_steps"]:
                cache.notes.append(f"{v.label} on {n}: SIS seeds {cache.seed} and {cache.seed + 1} disagree beyond "
                                   f"3 times their combined reported s.e. + 0.01 at t = "
                                   f"{', '.join(map(str, chk['disagree_steps']))} (the most, {chk['max_diff']:.3f} "
                                   f"in P(apple), at step {chk['step']}); the s.e. understates the error there: rerun "
                                   "with more --particles before reading this variant on this episode")
    return checks


def _reliability(df, eps: Mapping[str, Any], splits: int, seed: int) -> dict[str, dict]:
    """The people's split-half reliability over every episode (``"all"``) and per episode type."""
    cells = df.pivot_table(index="participant", columns=["episode", "step"], values="p_apple", aggfunc="first")
    rel = {"all": split_half(cells.to_numpy(), splits=splits, seed=seed)}
    for typ in sorted(set(df["type"])):
        cols = [c for c in cells.columns if episode_type(eps[c[0]]) == typ]
        rel[typ] = split_half(cells[cols].to_numpy(), splits=splits, seed=seed)
    return rel


def _fit_all(cache, variants, df, grid, settings, fit_score, pid, counts, data, summary, progress,
             client=None) -> dict[str, Any]:
    """The held-out fit of every variant (``fit.json``); its rows are added to ``summary``."""
    from tqdm.auto import tqdm

    from .fit import grid_points

    names = sorted(set(df["episode"]))
    cache.fill([(v, s, n) for v in variants for s in grid_points(grid, settings, v.belief) for n in names],
               client=client, progress=progress)

    fit_res = {"grid": {k: list(v) for k, v in grid.items()}, "score": fit_score, "variants": {}}
    held = {}
    for v in tqdm(variants, desc="compare: fit", unit="variant", disable=not progress):
        f = fit_loeo(cache, v, df, grid, base=settings, score=fit_score, progress=progress)
        held[v] = f["pred"]
        rows = rows_for(v, f["pred"], df, pid, counts, data, "held-out fit")
        summary += rows
        fit_res["variants"][v.key] = {"label": v.label, "folds": f["folds"], "points": f["points"],
                                      "held_out": [r for r in rows if r["type"] == "all"][0]}
    fit_res["ranking"] = ranking(variants, held, [r for r in summary if r["settings"] == "held-out fit"], df)
    return fit_res


def _aligned(df, variants, preds: dict, ses: dict):
    """The judgments beside every variant's P(apple) and its s.e. (``aligned.csv``)."""
    aligned = df.drop(columns=["line"]).copy()
    for v in variants:
        aligned[f"{v.key}:p_apple"] = preds[v]
        aligned[f"{v.key}:se"] = ses[v]
    return aligned
