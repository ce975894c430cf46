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

import html
import math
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
from .episodes import SHIPPED, paper_episode3, shipped_episode

#: SIS particles the reproduction starts from: the engine's defaults (per-hypothesis populations
#: with strata, the effort grown until the error is below 0.02 or 16,000 particles are spent),
#: so that the demo shows what a user gets. (The earlier shared population needed 40,000
#: particles to hold the claims, and the per-hypothesis one without strata ended
#: ``misleading_pi_p`` on the wrong side.)
REPRODUCTION_PARTICLES = 1000

__all__ = ["run_models", "reproduce", "reproduce_into", "REPRODUCTION_FILES", "MODEL_RUNS", "ALL_SEEING_LABEL", "all_seeing_variant", "interval",
           "belief_feedback", "heads_right_step", "Z", "BAND"]

#: (label, perspective, belief) of the curves drawn for every episode
MODEL_RUNS = (
    ("PublicSelf (deterministic)", "publicself", "deterministic"),
    ("PublicSelf (probabilistic)", "publicself", "probabilistic"),
    ("BToM (deterministic)", "btom", "deterministic"),
    ("BToM (probabilistic)", "btom", "probabilistic"),
    ("PrivateSelf (deterministic)", "privateself", "deterministic"),
)
_COLORS = ("tab:red", "tab:orange", "tab:blue", "tab:cyan", "tab:gray")
#: label of the all-seeing observer's curve (blind episodes)
ALL_SEEING_LABEL = "BToM, all-seeing observer (deterministic)"
#: half-width of the intervals, in Monte Carlo standard errors
Z = 3.0
#: the band around even odds of the blind and agreement claims
BAND = 0.05
#: cos(heading) above which the actor heads right (within about 45 degrees of east)
RIGHT_COS = 0.7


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


def interval(p, se, z: float = Z) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, hi) = p -/+ z * se`` clipped to [0, 1]. A NaN ``se`` (no estimate of the error) gives
    [0, 1] for ``z > 0`` (nothing can be decided there) and the point for ``z = 0``."""
    p = np.asarray(p, dtype=float)
    se = np.broadcast_to(np.asarray(se, dtype=float), p.shape)
    half = np.where(np.isnan(se), np.inf if z > 0 else 0.0, z * np.nan_to_num(se, nan=0.0))
    return np.clip(p - half, 0.0, 1.0), np.clip(p + half, 0.0, 1.0)


def belief_feedback(p_true_det, p_true_prob, se_prob, *, se_det=0.0, z: float = Z) -> dict[str, Any]:
    """The belief-feedback metric of one misleading episode, on intervals.

    ``p_true_*`` are the curves of P(true intention) of deterministic and probabilistic PublicSelf,
    ``se_*`` their Monte Carlo standard errors. Returns ``peak_wrong_det`` (the lower end of the
    deterministic curve's peak P(wrong intention) = 1 - P(true)), ``peak_wrong_prob`` (the upper end
    of the probabilistic one's), ``final_true_prob`` (the lower end of the probabilistic curve's
    final P(true)), ``softer`` (``peak_wrong_prob < peak_wrong_det``), ``true_side``
    (``final_true_prob > 0.5``) and ``holds`` (both). A curve that ends at 0 and its mirror image
    that ends at 1 are at the same distance from even odds, but only the one ending on the true side
    can hold."""
    lo_d, hi_d = interval(p_true_det, se_det, z)
    lo_p, hi_p = interval(p_true_prob, se_prob, z)
    peak_det = float((1.0 - hi_d).max())
    peak_prob = float((1.0 - lo_p).max())
    final = float(lo_p[-1])
    softer, true_side = peak_prob < peak_det, final > 0.5
    return {"peak_wrong_det": peak_det, "peak_wrong_prob": peak_prob, "final_true_prob": final,
            "softer": bool(softer), "true_side": bool(true_side), "holds": bool(softer and true_side)}


def heads_right_step(ep, cos_min: float = RIGHT_COS) -> int | None:
    """The first step ``t`` (0 .. T - 1) at which the observer sees the actor
    (``observer_sees_actor[t]``) and the actor's heading before action ``t`` has
    ``cos(heading) > cos_min`` (it points right); None if there is none."""
    seen = ep.flags("observer_sees_actor")[: len(ep.actions)]
    right = np.cos(ep.poses[: len(ep.actions), 2]) > cos_min
    idx = np.flatnonzero(seen & right)
    return int(idx[0]) if len(idx) else None


def _p_true(post, ep) -> np.ndarray:
    return post.p_intention[:, 0 if ep.target == "apple" else 1]


def _se(post) -> np.ndarray:
    return np.asarray(post.mc_se, dtype=float)


def _se_max(post) -> float:
    se = _se(post)
    return float("nan") if np.isnan(se).any() else float(se.max()) if len(se) else 0.0


def _se_text(post) -> str:
    s = _se_max(post)
    return "exact, s.e. 0" if s == 0 else f"max s.e. {s:.3f}"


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
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p_pub = _p_true(posts["PublicSelf (deterministic)"], ep)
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
        p = _p_true(post, ep)
        se = np.nan_to_num(_se(post), nan=0.0)
        band = bool((se > 0).any())
        ax.plot(post.t, p, color=c, label=label + (" +/- 3 s.e." if band else ""), lw=1.6 if "Public" in label else 1.1,
                ls="-" if "deterministic" in label else "--")
        if band:
            lo, hi = interval(p, se, Z)
            ax.fill_between(post.t, lo, hi, where=se > 0, color=c, alpha=0.2, lw=0, interpolate=False)
            banded = True
    for label, post in (extra or {}).items():
        ax.plot(post.t, _p_true(post, ep), color="tab:purple", ls=":", lw=1.4, label=label)
    for t in np.flatnonzero(~posts["BToM (deterministic)"].action_observed.astype(bool)):
        ax.axvspan(t - 0.5, t + 0.5, color="0.92", lw=0, zorder=0)
    for t in steps:
        ax.axvline(t, color="0.6", lw=0.6, ls=":")
    ax.axhline(0.5, color="0.5", lw=0.5)
    ylabel = f"P(intention = {ep.target})"
    if banded:
        ylabel += "\n(bands: +/- 3 Monte Carlo s.e.)"
    ax.set(xlabel="step t (grey: the observer does not see the action)", ylabel=ylabel, ylim=(-0.02, 1.02))
    ax.legend(fontsize=7, ncol=3, loc="lower right")
    fig.suptitle(f"{name}: {ep.meta.get('episode_type', '')} episode, actor {ep.policy}, target {ep.target}", fontsize=10)
    fig.tight_layout()
    render.save_figure(fig, path, dpi=110)


# ---------------------------------------------------------------------- the claims
def _f(x: float) -> str:
    return "nan" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.3f}"


def _simple(pt, se, z):
    lo, hi = interval(pt, se, z)
    lo_c, hi_c = np.r_[0.5, lo], np.r_[0.5, hi]  # from the prior, before the first action
    n = len(lo_c)
    rise = float(max(lo_c[min(i + 5, n - 1)] - hi_c[i] for i in range(n - 1)))
    return {"final": float(pt[-1]), "final_lo": float(lo[-1]), "rise": rise,
            "holds": bool(lo[-1] >= 0.9 and rise >= 0.3)}


def _misleading(pt, se, z):
    lo, hi = interval(pt, se, z)
    wrong, w_lo, w_hi = 1.0 - pt, 1.0 - hi, 1.0 - lo
    t1 = int(np.argmax(wrong))
    later = float(w_hi[t1:].min())
    return {"peak_wrong": float(w_lo[t1]), "t_peak": t1, "later_min": later,
            "holds": bool(w_lo[t1] > 0.5 and w_lo[t1] - later >= 0.2)}


def _blind(pub, pub_se, seeing, seeing_se, z):
    lo, hi = interval(pub, pub_se, z)
    dev_pub = float(np.maximum(np.abs(lo - 0.5), np.abs(hi - 0.5)).max())
    lo, hi = interval(seeing, seeing_se, z)
    dev_seeing = float(np.maximum.reduce([lo - 0.5, 0.5 - hi, np.zeros_like(lo)]).max())
    return {"publicself_dev": dev_pub, "all_seeing_dev": dev_seeing,
            "holds": bool(dev_pub <= BAND and dev_seeing > BAND)}


def _gap(a, se_a, b, se_b, z):
    """(lower, upper) bound of max_t |a - b| with both curves' errors."""
    d = np.abs(np.asarray(a) - np.asarray(b))
    s = np.nan_to_num(np.asarray(se_a, float) + np.asarray(se_b, float), nan=np.inf) * z if z > 0 else 0.0
    return float(np.maximum(d - s, 0.0).max()), float(np.minimum(d + s, 1.0).max())


def _asymmetry(gaps_diff, gaps_same):
    g_d = max(g[0] for g in gaps_diff.values())
    g_s = max(g[1] for g in gaps_same.values())
    return {"differing_lower": g_d, "shared_upper": g_s, "holds": bool(g_d > g_s and g_s <= BAND)}


def _observation(p_btom, se_btom, p_pub, se_pub, t_r, t_l, z):
    lo_b, hi_b = interval(p_btom, se_btom, z)
    rise = float(lo_b[t_l] - hi_b[t_r])
    p_pub, se_pub = np.asarray(p_pub, float), np.asarray(se_pub, float)
    s = np.nan_to_num(se_pub, nan=np.inf)
    win = slice(t_r, t_l + 1)
    drift = float((np.abs(p_pub[win] - p_pub[t_r]) + z * (s[win] + s[t_r]) if z > 0 else
                   np.abs(p_pub[win] - p_pub[t_r])).max())
    return {"btom_rise": rise, "publicself_drift": drift, "holds": bool(rise >= 0.05 and drift <= BAND)}


def _claims(eps: dict, results: dict, seeing: dict | None = None) -> list[dict[str, Any]]:
    """The claims table (see the module docstring). ``seeing`` maps blind episodes to the
    posterior of deterministic BToM for the all-seeing observer."""
    claims = []
    seeing = seeing or {}

    def add(claim, episode, kind, measured, holds, values, why=""):
        claims.append({"claim": claim, "episode": episode, "kind": kind, "measured": measured, "holds": bool(holds),
                       "note": why, "values": values})

    def decided(res, at_point, fail_note):
        """The note of a claim: empty if it holds; else whether only the intervals make it fail."""
        if res["holds"]:
            return ""
        if at_point["holds"]:
            return "holds at the point estimates but not on the 3-s.e. intervals: undecided at this particle count"
        return fail_note

    PD, PP = "PublicSelf (deterministic)", "PublicSelf (probabilistic)"
    BD, BP = "BToM (deterministic)", "BToM (probabilistic)"
    for name, ep in eps.items():
        kind = SHIPPED[name][0]
        posts = results[name]
        pd_, pp_ = posts[PD], posts[PP]
        pt, se = _p_true(pd_, ep), _se(pd_)
        if kind == "simple":
            r, r0 = _simple(pt, se, Z), _simple(pt, se, 0.0)
            add("simple: P(true intention) rises sharply and ends >= 0.9 (deterministic PublicSelf)", name, "reproduced",
                f"final P(true) {_f(r['final'])} (lower end {_f(r['final_lo'])}), largest 5-step rise {_f(r['rise'])}; "
                f"{_se_text(pd_)}", r["holds"], {**r, "holds_at_point_values": r0["holds"], "se_max": _se_max(pd_)},
                decided(r, r0, "the rise is gradual or the final probability is below 0.9"))
        elif kind == "misleading":
            r, r0 = _misleading(pt, se, Z), _misleading(pt, se, 0.0)
            add("misleading: P(wrong intention) first exceeds 0.5, then falls by >= 0.2 (deterministic PublicSelf)", name,
                "reproduced", f"peak P(wrong) {_f(r['peak_wrong'])} at t={r['t_peak']}, later min {_f(r['later_min'])}; "
                f"{_se_text(pd_)}", r["holds"], {**r, "holds_at_point_values": r0["holds"], "se_max": _se_max(pd_)},
                decided(r, r0, "the model is never misled past even odds, or does not recover"))
            ptp, sep = _p_true(pp_, ep), _se(pp_)
            r, r0 = belief_feedback(pt, ptp, sep, se_det=se), belief_feedback(pt, ptp, sep, se_det=se, z=0.0)
            fail = [] if r["softer"] else ["probabilistic PublicSelf is misled as far as the deterministic one (or further)"]
            if not r["true_side"]:
                fail.append("probabilistic PublicSelf does not end on the true side")
            add("belief feedback: probabilistic PublicSelf is misled less than deterministic and ends on the true side",
                name, "reproduced",
                f"peak P(wrong): deterministic {_f(r['peak_wrong_det'])}, probabilistic {_f(float((1 - ptp).max()))} "
                f"(upper end {_f(r['peak_wrong_prob'])}); final P(true), probabilistic {_f(float(ptp[-1]))} "
                f"(lower end {_f(r['final_true_prob'])}); probabilistic {_se_text(pp_)}", r["holds"],
                {**r, "holds_at_point_values": r0["holds"], "se_max": _se_max(pp_)}, decided(r, r0, "; ".join(fail)))
        else:
            sv = seeing.get(name)
            if sv is None:
                add("blind: PublicSelf stays within 0.05 of even odds; an all-seeing observer leaves that band", name,
                    "reproduced", "not measured: no all-seeing observer's posterior", False, {},
                    "run with the all-seeing variant (all_seeing_variant)")
            else:
                r = _blind(pd_.p_apple, se, sv.p_apple, _se(sv), Z)
                r0 = _blind(pd_.p_apple, se, sv.p_apple, _se(sv), 0.0)
                why = [] if r["publicself_dev"] <= BAND else ["the observer sees enough of the actor to read its intention"]
                if r["all_seeing_dev"] <= BAND:
                    why.append("even an observer who sees the whole field cannot read the intention: the behaviour "
                               "carries none under this likelihood, so the first half is no evidence")
                add("blind: deterministic PublicSelf stays within 0.05 of even odds; an all-seeing observer "
                    "(deterministic BToM, same likelihood) leaves that band", name, "reproduced",
                    f"max abs(P(apple) - 0.5): PublicSelf {_f(r['publicself_dev'])}, all-seeing BToM "
                    f"{_f(float(np.abs(sv.p_apple - 0.5).max()))} (interval's least distance {_f(r['all_seeing_dev'])}); "
                    f"{_se_text(pd_)}", r["holds"], {**r, "holds_at_point_values": r0["holds"]},
                    decided(r, r0, "; ".join(why)))
    # the paper's human observation (figure 7), on the episode 3 situation
    for name, ep in eps.items():
        if SHIPPED[name][0] != "blind" or not paper_episode3(ep):
            continue
        posts = results[name]
        t_r = heads_right_step(ep)
        seen = np.flatnonzero(ep.flags("observer_sees_actor")[: len(ep.actions)])
        t_l = int(seen[-1]) if len(seen) else None
        claim = ("observation (figure 7): once the actor heads right, probabilistic BToM raises P(pear) by >= 0.05 "
                 "while probabilistic PublicSelf stays within 0.05")
        if t_r is None or t_l is None or t_l <= t_r:
            add(claim, name, "observation", f"not measurable: heads right at t={t_r}, last witnessed step {t_l}", False,
                {"t_right": t_r, "t_last": t_l}, "the actor does not head right while witnessed before the last witnessed step")
            continue
        pb, pp_ = posts[BP], posts[PP]
        args = (pb.p_pear, _se(pb), pp_.p_pear, _se(pp_), t_r, t_l)
        r, r0 = _observation(*args, Z), _observation(*args, 0.0)
        why = []
        if r["btom_rise"] < 0.05:
            why.append("BToM's P(pear) does not rise by 0.05 on the intervals" +
                       (" (it falls at the point estimates)" if r0["btom_rise"] < 0 else "") +
                       "; the participants reasoned from the apple they saw in the middle of the field (fewer "
                       "apples left elsewhere), an inference the model observer does not make here under pi_meta")
        if r["publicself_drift"] > BAND:
            why.append("PublicSelf's P(pear) interval leaves the 0.05 band around its value at t_r")
        add(claim, name, "observation",
            f"heads right at t_r={t_r}, last witnessed t_l={t_l}; P(pear) BToM {_f(float(pb.p_pear[t_r]))} -> "
            f"{_f(float(pb.p_pear[t_l]))} (rise on intervals {_f(r['btom_rise'])}, {_se_text(pb)}); PublicSelf "
            f"{_f(float(pp_.p_pear[t_r]))} -> {_f(float(pp_.p_pear[t_l]))} (largest drift with errors "
            f"{_f(r['publicself_drift'])}, {_se_text(pp_)})", r["holds"],
            {**r, "t_right": t_r, "t_last": t_l, "holds_at_point_values": r0["holds"]},
            decided(r, r0, "; ".join(why)))
    # information asymmetry, over all six episodes
    diff_info, same_info, diff0, same0 = {}, {}, {}, {}
    for name, ep in eps.items():
        posts = results[name]
        a, b = posts[BP], posts[PP]
        inside = ep.flags("observer_sees_fruit")[0]
        seen = ep.flags("memory")[-1]
        differs = bool((inside & ~seen).any())
        (diff_info if differs else same_info)[name] = _gap(a.p_apple, _se(a), b.p_apple, _se(b), Z)
        (diff0 if differs else same0)[name] = _gap(a.p_apple, _se(a), b.p_apple, _se(b), 0.0)
    if diff_info and same_info:
        r, r0 = _asymmetry(diff_info, same_info), _asymmetry(diff0, same0)
        se_all = float(np.max([_se_max(results[n][m]) for n in eps for m in (BP, PP)]))
        add("information asymmetry: probabilistic BToM and PublicSelf differ where the observer sees a fruit the actor "
            "never saw, and agree within 0.05 where they share the area", "all", "reproduced",
            f"max abs(BToM - PublicSelf) (probabilistic): differing information {_f(max(g[0] for g in diff0.values()))}, "
            f"lower bound {_f(r['differing_lower'])} ({', '.join(diff_info)}); shared "
            f"{_f(max(g[0] for g in same0.values()))}, upper bound {_f(r['shared_upper'])} ({', '.join(same_info)}); "
            f"bounds +/- 3 (s.e. BToM + s.e. PublicSelf), max s.e. {_f(se_all)}", r["holds"],
            {**r, "holds_at_point_values": r0["holds"], "gaps": {n: list(g) for n, g in {**diff_info, **same_info}.items()}},
            decided(r, r0, "the gap is not larger where the information differs, or the shared episodes do not agree "
                           "within 0.05"))
    else:
        add("information asymmetry: BToM and PublicSelf differ where information differs", "all", "reproduced",
            "not measurable: " + ("no episode where the observer sees a fruit the actor never saw" if not diff_info
                                  else "no episode with shared information"), False, {},
            "the six episodes do not contain both situations")
    det_same = max(float(np.abs(results[n][BD].p_apple - results[n][PD].p_apple).max()) for n in eps)
    add("deterministic mode: BToM and PublicSelf agree when the observer's assumed cone is the true cone", "all",
        "identity", f"max abs(BToM - PublicSelf) (deterministic) {det_same:.2e}", det_same < 1e-9,
        {"max_abs_diff": det_same},
        "holds by construction: with equal cones the attributed knowledge is the same function of what both can see")
    return claims


def _table_md(claims) -> str:
    lines = ["| claim | episode | measured | holds | note |", "|---|---|---|---|---|"]
    for c in claims:
        lines.append(f"| {c['claim']} | {c['episode']} | {c['measured']} | {'yes' if c['holds'] else '**no**'} | {c['note']} |")
    return "\n".join(lines)


def _summary(claims) -> dict[str, dict[str, int]]:
    out = {}
    for k in ("reproduced", "observation", "identity"):
        cs = [c for c in claims if c["kind"] == k]
        out[k] = {"hold": sum(c["holds"] for c in cs), "total": len(cs)}
    return out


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
    claims = _claims(eps, results, seeing)
    wall = time.perf_counter() - t0
    write_json(out / "claims.json", claims)
    summ = _summary(claims)
    rep, obs = summ["reproduced"], summ["observation"]
    md = ["# Reproduction of Fukuchi et al. (HAI 2018) with ppl-publicself",
          "",
          f"Six shipped episodes (found by `publicself episodes --search`, criteria in "
          f"`ppl_publicself/paper/episodes.py`), each under PublicSelf, BToM and PrivateSelf with the shipped "
          f"`pi_meta` likelihood ({lik!r}), and, on the blind episodes, deterministic BToM for an observer who sees the "
          f"whole field; SIS at the engine's defaults (seed {seed}: per-hypothesis populations from {particles} "
          f"particles, grown until every step's error is below 0.02 or the budget is spent) for probabilistic beliefs, "
          f"exact enumeration for deterministic ones. Wall time {wall:.0f} s.",
          "",
          f"## Claims ({rep['hold']} of {rep['total']} reproduced results hold)",
          "",
          "Thresholds are fixed in `ppl_publicself/paper/reproduce.py`. Claims on probabilistic (SIS) curves are "
          "decided on the intervals P -/+ 3 Monte Carlo s.e., conservatively; deterministic curves are exact.",
          "",
          _table_md([c for c in claims if c["kind"] == "reproduced"]),
          "",
          f"### The paper's human observation ({obs['hold']} of {obs['total']} hold)",
          "",
          "What three of the paper's participants did in its episode 3 (figure 7), set against the models.",
          "",
          _table_md([c for c in claims if c["kind"] == "observation"]),
          "",
          "### Identities (checks of the code, not evidence)",
          "",
          "These hold by construction of the models; they are not counted above.",
          "",
          _table_md([c for c in claims if c["kind"] == "identity"]),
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
    write_text(out / "report.html", _to_html(text))
    return {"out": str(out), "claims": claims, "summary": summ, "wall_time_s": wall}


def _to_html(md: str) -> str:
    """A small Markdown-to-HTML rendering (headings, tables, images, paragraphs) for the report."""
    body, table = [], []

    def flush_table():
        if not table:
            return
        rows = [r.strip("|").split("|") for r in table if not set(r.replace("|", "").strip()) <= set("-")]
        body.append("<table>")
        for i, r in enumerate(rows):
            tag = "th" if i == 0 else "td"
            body.append("<tr>" + "".join(f"<{tag}>{_inline(c.strip())}</{tag}>" for c in r) + "</tr>")
        body.append("</table>")
        table.clear()

    for line in md.splitlines():
        if line.startswith("|"):
            table.append(line)
            continue
        flush_table()
        if line.startswith("### "):
            body.append(f"<h3>{html.escape(line[4:])}</h3>")
        elif line.startswith("## "):
            body.append(f"<h2>{html.escape(line[3:])}</h2>")
        elif line.startswith("# "):
            body.append(f"<h1>{html.escape(line[2:])}</h1>")
        elif line.startswith("!["):
            alt, src = line[2:].split("](")
            body.append(f'<p><img src="{html.escape(src.rstrip(")"))}" alt="{html.escape(alt)}" style="max-width:100%"></p>')
        elif line.strip():
            body.append(f"<p>{_inline(line)}</p>")
    flush_table()
    style = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.4}"
             "table{border-collapse:collapse}td,th{border:1px solid #bbb;padding:4px 8px;font-size:90%}")
    return f"<!doctype html><html><head><meta charset='utf-8'><title>Reproduction</title><style>{style}</style></head>" \
           f"<body>{''.join(body)}</body></html>"


def _inline(s: str) -> str:
    s = html.escape(s)
    import re

    s = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", s)
    s = re.sub(r"`(.+?)`", r"<code>\1</code>", s)
    return s
