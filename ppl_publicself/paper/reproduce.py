"""``publicself reproduce``: the paper's six episodes under every model, figures in the paper's
form, and a report with a claims table (``report.md``, ``report.html``, ``claims.json``).

Every claim is measured, compared with a threshold fixed here before looking at the results, and
reported as holding or not; nothing is hidden, and every claim can fail.

**Intervals, not point values.** A probabilistic (SIS) curve carries Monte Carlo error: each step's
P(apple) has a standard error ``se`` that SIS reports (from its genealogy; the same s.e.
applies to P(pear) = 1 - P(apple)). Claims are decided on the interval ``P -/+ 3 se`` (clipped to
[0, 1]), conservatively: "ends >= 0.9" needs the lower end >= 0.9, "stays within 0.05 of 0.5" needs
the whole interval inside the band, "leaves the band" needs the whole interval outside it. A step
without an s.e. (NaN) gets the interval [0, 1]. Deterministic beliefs are
computed by exact enumeration (se 0: the interval is the point). The ``measured`` text reports the
s.e.; every claim also records ``values`` (the numbers behind the text) and whether it would hold
at the point estimates (``values["holds_at_point_values"]``), so that a claim failing only for
want of particles is told apart from one the estimates contradict.

**Kinds.** Each claim has a ``kind``: ``"reproduced"`` (a result of the paper, measured here: only
these are counted in the report's "N of M hold"), ``"identity"`` (holds by construction of the
models: a check of the code, not evidence) or ``"observation"`` (the paper's report of its
participants, set against the models).

Reproduced results (``kind = "reproduced"``):

* **simple** (per simple episode; deterministic PublicSelf): P(true intention) ends >= 0.9 and, on
  the curve that starts from the prior 0.5 before the first action, rises by >= 0.3 from some step
  to the step 5 later (or the last step).
* **misleading** (per misleading episode; deterministic PublicSelf): P(wrong intention) exceeds
  0.5 at its peak, and falls by >= 0.2 from the peak by a later step.
* **belief feedback** (per misleading episode; :func:`belief_feedback`): probabilistic
  PublicSelf's peak P(wrong intention) (the upper end of its interval, over all steps) is below
  deterministic PublicSelf's peak P(wrong intention) (the lower end of its interval), and
  probabilistic PublicSelf ends on the true side (the lower end of its final P(true) > 0.5). Unlike
  a distance from even odds, this tells a curve ending at 0 from one ending at 1.
* **blind** (per blind episode): deterministic PublicSelf stays within 0.05 of 0.5 at every step,
  *and* an observer who sees the whole field (:func:`all_seeing_variant`: the same actions
  replayed with the observer's area widened to every column) reading the actor with deterministic
  BToM and the same likelihood leaves that band at some step. The second half is what makes the
  first informative: the actor's behaviour does carry its intention, and PublicSelf stays at even
  odds because of the information asymmetry, not because the likelihood is indifferent.
* **information asymmetry** (over the six episodes; probabilistic BToM against probabilistic
  PublicSelf): with ``d_t = |P_BToM(t) - P_PublicSelf(t)|`` and ``s_t = 3 (se_BToM(t) +
  se_PublicSelf(t))``, the episodes where the observer sees a fruit the actor never saw have a
  larger gap (lower bound ``max_t (d_t - s_t)``) than the largest upper bound ``max_t (d_t + s_t)``
  of the episodes where they share what is in the area, and in those the upper bound is <= 0.05
  (they agree within 0.05).

Identity (``kind = "identity"``):

* **deterministic BToM = PublicSelf** (over the six episodes): with the observer's assumed cone
  equal to the true one, the two give the same P(apple) to within 1e-9 at every step. This holds
  by construction (the attributed knowledge is the same function of what both can see).

The paper's human observation (``kind = "observation"``):

* **figure 7** (per blind episode in the paper's episode 3 situation,
  :func:`~ppl_publicself.paper.episodes.paper_episode3`: the shipped ``blind_pi_a``): three
  participants raised P(pear) once the actor headed right, reasoning that an apple is already in
  the middle of the field. Let ``t_r`` be the first step ``t`` at which the observer sees the actor
  (``observer_sees_actor[t]``) and the actor's heading before action ``t`` points right
  (``cos(heading) > 0.7``, within about 45 degrees of east; :func:`heads_right_step`), and ``t_l``
  the last step at which the observer sees the actor. The claim: probabilistic BToM's P(pear) rises
  by >= 0.05 from ``t_r`` to ``t_l`` (lower end at ``t_l`` minus upper end at ``t_r``), while
  probabilistic PublicSelf's P(pear) stays within 0.05 of its value at ``t_r`` at every step
  ``t_r .. t_l`` (``|P(t) - P(t_r)| + 3 (se(t) + se(t_r)) <= 0.05``).
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from .. import inference, models
from ..world import render
from ..world.config import ObserverArea
from ..world.episode import replay
from ..output import write_json, write_text
from ..reporting import MODEL_COLORS, STEP_XLABEL, even_odds_line, markdown_to_html, pyplot, shade_unobserved
from .claims import (BAND, RIGHT_COS, Z, belief_feedback, claims_summary, claims_table_md, heads_right_step, interval,
                     mc_se, p_true)
from .claims import claims as measure_claims
from .episodes import SHIPPED, shipped_episode

#: SIS particles the reproduction starts from: the engine's defaults (per-hypothesis populations
#: with strata, the effort grown until the error is below 0.02 or 16,000 particles are spent),
#: so that the demo shows what a user gets. (The earlier shared population needed 40,000
#: particles to hold the claims, and the per-hypothesis one without strata ended
#: ``misleading_pi_p`` on the wrong side.)
REPRODUCTION_PARTICLES = inference.SIS.particles

__all__ = ["run_models", "reproduce", "reproduce_into", "REPRODUCTION_FILES", "MODEL_RUNS", "ALL_SEEING_LABEL", "all_seeing_variant", "interval",
           "belief_feedback", "heads_right_step", "Z", "BAND", "RIGHT_COS"]

#: (label, perspective, belief) of the curves drawn for every episode
MODEL_RUNS = (
    ("PublicSelf (deterministic)", "publicself", "deterministic"),
    ("PublicSelf (probabilistic)", "publicself", "probabilistic"),
    ("BToM (deterministic)", "btom", "deterministic"),
    ("BToM (probabilistic)", "btom", "probabilistic"),
    ("PrivateSelf (deterministic)", "privateself", "deterministic"),
)
#: the colour of each curve of :data:`MODEL_RUNS`
_COLORS = tuple(MODEL_COLORS[f"{persp}/{belief}"] for _, persp, belief in MODEL_RUNS)
#: label of the all-seeing observer's curve (blind episodes)
ALL_SEEING_LABEL = "BToM, all-seeing observer (deterministic)"


def run_models(ep, likelihood, *, particles: int = REPRODUCTION_PARTICLES, seed: int = 0, islands: int = 1,
               max_particles: int | None = None, populations: str | None = None) -> dict[str, Any]:
    """Posteriors of every model in :data:`MODEL_RUNS` on ``ep``: exact enumeration for
    deterministic beliefs, SIS from ``particles`` particles for probabilistic ones, at the
    engine's defaults (per-hypothesis populations, effort grown up to ``max_particles``);
    ``populations="shared"`` (the default when ``islands > 1``) is the earlier scheme (``islands``
    islands of one population)."""
    if populations is None:
        populations = "shared" if islands > 1 else "hypothesis"
    out = {}
    for label, persp, belief in MODEL_RUNS:
        spec = models.make(persp, belief=belief, likelihood=likelihood)
        engine = inference.Enumeration(draws=0) if belief == "deterministic" else \
            inference.SIS(particles=particles, islands=islands, seed=seed, draws=0, max_particles=max_particles,
                          populations=populations)
        out[label] = inference.infer(ep, spec, engine)
    return out


def all_seeing_variant(ep):
    """``ep`` as seen by an observer whose area is the whole field.

    The episode's actions are replayed under ``ep.config`` with the observer's area widened to every
    column (``ObserverArea(cols=(0, cols - 1))``, full height). Physics does not depend on the
    observer's area, so the actor's poses (and what it sees) are unchanged; the observer's
    visibility flags are recomputed: it sees the actor at every step and every fruit from the
    start. Target, policy name, seed and metadata are kept. Used by the blind claim: an observer
    with this view can read the actor's intention from its behaviour, one with the shipped area
    cannot."""
    cfg = ep.config.replace(observer_area=ObserverArea(cols=(0, ep.config.cols - 1)))
    scenario = ep.scenario
    if scenario.observer_area is not None:  # a scenario's own area would override the config's
        import dataclasses

        scenario = dataclasses.replace(scenario, observer_area=cfg.observer_area)
    out = replay(scenario, ep.actions, cfg, target=ep.target, policy=ep.policy, seed=ep.seed)
    if len(out.actions) != len(ep.actions) or not np.array_equal(out.poses, ep.poses):
        raise RuntimeError("the replay under the all-seeing observer does not reproduce the episode's poses")
    out.meta = dict(ep.meta)
    return out


def _frames_steps(ep, p_true: np.ndarray) -> list[int]:
    """Frames to show: the start, the middle, the end, and the step of the largest change in
    P(true intention) when that is not the first step."""
    T = len(ep.actions)
    steps = {0, T // 2, T}
    jump = int(np.argmax(np.abs(np.diff(np.r_[0.5, p_true])))) if T else 0
    if jump >= 2:
        steps.add(jump)
    return sorted(steps)


def episode_figure(name: str, ep, posts: dict, path: Path, extra: dict | None = None) -> None:
    """Frames from the observer's and the actor's view at chosen steps, and each model's curve;
    probabilistic curves carry a shaded band of +/- 3 Monte Carlo standard errors (where the s.e.
    is positive). ``extra`` maps labels to further posteriors to draw (dotted)."""
    plt = pyplot()
    p_pub = p_true(posts["PublicSelf (deterministic)"], ep)
    steps = _frames_steps(ep, p_pub)
    poses = ep.poses
    fig = plt.figure(figsize=(11, 6.2))
    gs = fig.add_gridspec(3, len(steps), height_ratios=[1.0, 0.8, 1.5])
    for j, t in enumerate(steps):
        ax = fig.add_subplot(gs[0, j])
        ax.imshow(render.observer_view(ep.config, ep.scenario, poses[t]))
        ax.set_title(f"t = {t} (observer's view)", fontsize=8)
        ax.axis("off")
        ax = fig.add_subplot(gs[1, j])
        ax.imshow(render.actor_view(ep.config, ep.scenario, poses[t]))
        ax.set_title(f"t = {t} (actor's view)", fontsize=8)
        ax.axis("off")
    ax = fig.add_subplot(gs[2, :])
    banded = False
    for (label, post), c in zip(posts.items(), _COLORS):
        p = p_true(post, ep)
        se = np.nan_to_num(mc_se(post), nan=0.0)
        band = bool((se > 0).any())
        ax.plot(post.t, p, color=c, label=label + (" +/- 3 s.e." if band else ""), lw=1.6 if "Public" in label else 1.1,
                ls="-" if "deterministic" in label else "--")
        if band:
            lo, hi = interval(p, se, Z)
            ax.fill_between(post.t, lo, hi, where=se > 0, color=c, alpha=0.2, lw=0, interpolate=False)
            banded = True
    for label, post in (extra or {}).items():
        ax.plot(post.t, p_true(post, ep), color="tab:purple", ls=":", lw=1.4, label=label)
    shade_unobserved(ax, posts["BToM (deterministic)"].action_observed)
    for t in steps:
        ax.axvline(t, color="0.6", lw=0.6, ls=":")
    even_odds_line(ax)
    ylabel = f"P(intention = {ep.target})"
    if banded:
        ylabel += "\n(bands: +/- 3 Monte Carlo s.e.)"
    ax.set(xlabel=STEP_XLABEL, ylabel=ylabel, ylim=(-0.02, 1.02))
    ax.legend(fontsize=7, ncol=3, loc="lower right")
    fig.suptitle(f"{name}: {ep.meta.get('episode_type', '')} episode, actor {ep.policy}, target {ep.target}", fontsize=10)
    fig.tight_layout()
    render.save_figure(fig, path, dpi=110)


#: what a reproduction folder holds; an earlier one with only these entries may be replaced whole
REPRODUCTION_FILES = ("report.md", "report.html", "claims.json", "figures", "posteriors")


def reproduce(out: str | os.PathLike = "reproduction", *, likelihood="pi_meta", particles: int = REPRODUCTION_PARTICLES,
              seed: int = 0, progress: bool = True, study_table: str | None = None,
              max_particles: int | None = None) -> dict[str, Any]:
    """Run every model on the six shipped episodes (and the all-seeing observer on the blind ones);
    write figures, posterior CSVs (with the Monte Carlo s.e. column ``se``) and the report to
    ``out``. Returns ``out``, the ``claims``, ``summary`` (per kind: how many hold of how many) and
    the wall time.

    The folder is written aside and swapped in whole at the end
    (:func:`ppl_publicself.output.output_folder`): an interrupted or failed run leaves an earlier
    result at ``out`` exactly as it was. ``out`` must be new, empty, or an earlier reproduction
    (entries :data:`REPRODUCTION_FILES` only)."""
    from ..output import output_folder

    with output_folder(out, "out", known=REPRODUCTION_FILES) as stage:
        res = reproduce_into(stage, likelihood=likelihood, particles=particles, seed=seed, progress=progress,
                             study_table=study_table, max_particles=max_particles)
    return {**res, "out": str(out)}


def reproduce_into(out: str | os.PathLike, *, likelihood="pi_meta", particles: int = REPRODUCTION_PARTICLES,
                   seed: int = 0, progress: bool = True, study_table: str | None = None,
                   max_particles: int | None = None) -> dict[str, Any]:
    """:func:`reproduce`, writing file by file into the existing folder ``out`` (no swap; for a
    caller that stages the folder itself, like ``publicself demo``)."""
    from tqdm.auto import tqdm

    from ..policies.likelihood import get_likelihood

    t0 = time.perf_counter()
    out = Path(out)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    (out / "posteriors").mkdir(parents=True, exist_ok=True)
    lik = get_likelihood(likelihood)
    eps = {name: shipped_episode(name) for name in SHIPPED}
    results, seeing = {}, {}
    for name, ep in tqdm(eps.items(), desc="reproduce", unit="episode", disable=not progress):
        posts = run_models(ep, lik, particles=particles, seed=seed, max_particles=max_particles)
        results[name] = posts
        for label, post in posts.items():
            post.to_csv(out / "posteriors" / f"{name}__{label.split()[0].lower()}_{post.belief}.csv")
        extra = None
        if SHIPPED[name][0] == "blind":
            sv = inference.infer(all_seeing_variant(ep), models.make("btom", belief="deterministic", likelihood=lik),
                                 inference.Enumeration(draws=0))
            seeing[name] = sv
            sv.to_csv(out / "posteriors" / f"{name}__btom-allseeing_deterministic.csv")
            extra = {ALL_SEEING_LABEL: sv}
        episode_figure(name, ep, posts, out / "figures" / f"{name}.png", extra=extra)
    claims = measure_claims(eps, results, seeing)
    wall = time.perf_counter() - t0
    write_json(out / "claims.json", claims)
    summ = claims_summary(claims)
    rep, obs = summ["reproduced"], summ["observation"]
    md = ["# Reproduction of Fukuchi et al. (HAI 2018) with ppl-publicself",
          "",
          f"Six shipped episodes (found by `publicself episodes --search`, criteria in "
          f"`ppl_publicself/paper/episodes.py`), each under PublicSelf, BToM and PrivateSelf with the shipped "
          f"`pi_meta` likelihood ({lik!r}), and, on the blind episodes, deterministic BToM for an observer who sees the "
          f"whole field; SIS at the engine's defaults (seed {seed}: one exact population while the states fit in "
          f"{inference.SIS.exact_states:,}, then per-hypothesis populations from {particles} particles, grown until "
          f"every step's error is below 0.02 or the budget is spent, each larger run exact while its states fit in "
          f"{inference.SIS.exact_growth} per particle) for probabilistic beliefs, "
          f"exact enumeration for deterministic ones. Wall time {wall:.0f} s.",
          "",
          f"## Claims ({rep['hold']} of {rep['total']} reproduced results hold)",
          "",
          "Thresholds are fixed in `ppl_publicself/paper/reproduce.py`. Claims on probabilistic (SIS) curves are "
          "decided on the intervals P -/+ 3 Monte Carlo s.e., conservatively; deterministic curves are exact.",
          "",
          claims_table_md([c for c in claims if c["kind"] == "reproduced"]),
          "",
          f"### The paper's human observation ({obs['hold']} of {obs['total']} hold)",
          "",
          "What three of the paper's participants did in its episode 3 (figure 7), set against the models.",
          "",
          claims_table_md([c for c in claims if c["kind"] == "observation"]),
          "",
          "### Identities (checks of the code, not evidence)",
          "",
          "These hold by construction of the models; they are not counted above.",
          "",
          claims_table_md([c for c in claims if c["kind"] == "identity"]),
          "",
          "## Episodes", ""]
    for name, ep in eps.items():
        md += [f"### {name}", "",
               f"{SHIPPED[name][0]} episode, actor `{ep.policy}` (target {ep.target}), scenario seed "
               f"{ep.seed}, {len(ep.actions)} steps.", "", f"![{name}](figures/{name}.png)", ""]
    if study_table:
        md += ["## Simulated-observer study", "", study_table, ""]
    text = "\n".join(md)
    write_text(out / "report.md", text)
    write_text(out / "report.html", markdown_to_html(text))
    return {"out": str(out), "claims": claims, "summary": summ, "wall_time_s": wall}


#: the earlier private names, kept importable
_to_html, _claims = markdown_to_html, measure_claims
