"""The claims of ``publicself reproduce``, measured on the posteriors and decided on intervals.

What each claim says, its threshold and its kind are in :mod:`ppl_publicself.paper.reproduce`
(fixed there before looking at the results); this module measures them. Each claim is a dict
``{"claim", "episode", "kind", "measured", "holds", "note", "values"}``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .episodes import SHIPPED, paper_episode3

__all__ = ["claims", "claims_table_md", "claims_summary", "interval", "belief_feedback", "heads_right_step",
           "p_true", "mc_se", "Z", "BAND", "RIGHT_COS"]

#: half-width of the intervals, in Monte Carlo standard errors
Z = 3.0
#: the band around even odds of the blind and agreement claims
BAND = 0.05
#: cos(heading) above which the actor heads right (within about 45 degrees of east)
RIGHT_COS = 0.7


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


def p_true(post, ep) -> np.ndarray:
    """The posterior's P(true intention) at every step (the episode's target)."""
    return post.p_intention[:, 0 if ep.target == "apple" else 1]


def mc_se(post) -> np.ndarray:
    """The posterior's Monte Carlo standard error at every step (NaN where there is none)."""
    return np.asarray(post.mc_se, dtype=float)


def _se_max(post) -> float:
    se = mc_se(post)
    return float("nan") if np.isnan(se).any() else float(se.max()) if len(se) else 0.0


def _se_text(post) -> str:
    s = _se_max(post)
    return "exact, s.e. 0" if s == 0 else f"max s.e. {s:.3f}"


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


#: the labels of the posteriors the claims read (as in :data:`~ppl_publicself.paper.reproduce.MODEL_RUNS`)
PD, PP = "PublicSelf (deterministic)", "PublicSelf (probabilistic)"
BD, BP = "BToM (deterministic)", "BToM (probabilistic)"


def claims(eps: dict, results: dict, seeing: dict | None = None) -> list[dict[str, Any]]:
    """The claims table (see :mod:`ppl_publicself.paper.reproduce`): ``results`` maps each episode
    to its posteriors by label (:data:`~ppl_publicself.paper.reproduce.MODEL_RUNS`), ``seeing``
    maps blind episodes to the posterior of deterministic BToM for the all-seeing observer."""
    out = []
    seeing = seeing or {}
    for name, ep in eps.items():
        kind = SHIPPED[name][0]
        if kind == "simple":
            out.append(_simple_claim(name, ep, results[name]))
        elif kind == "misleading":
            out += _misleading_claims(name, ep, results[name])
        else:
            out.append(_blind_claim(name, ep, results[name], seeing.get(name)))
    # the paper's human observation (figure 7), on the episode 3 situation
    for name, ep in eps.items():
        if SHIPPED[name][0] == "blind" and paper_episode3(ep):
            out.append(_observation_claim(name, ep, results[name]))
    out.append(_asymmetry_claim(eps, results))
    out.append(_identity_claim(eps, results))
    return out


def _claim(claim, episode, kind, measured, holds, values, why="") -> dict[str, Any]:
    return {"claim": claim, "episode": episode, "kind": kind, "measured": measured, "holds": bool(holds),
            "note": why, "values": values}


def _decided(res, at_point, fail_note) -> str:
    """The note of a claim: empty if it holds; else whether only the intervals make it fail."""
    if res["holds"]:
        return ""
    if at_point["holds"]:
        return "holds at the point estimates but not on the 3-s.e. intervals: undecided at this particle count"
    return fail_note


def _simple_claim(name, ep, posts) -> dict[str, Any]:
    """simple: deterministic PublicSelf's P(true intention) rises sharply and ends >= 0.9."""
    pd_ = posts[PD]
    pt, se = p_true(pd_, ep), mc_se(pd_)
    r, r0 = _simple(pt, se, Z), _simple(pt, se, 0.0)
    return _claim("simple: P(true intention) rises sharply and ends >= 0.9 (deterministic PublicSelf)", name, "reproduced",
        f"final P(true) {_f(r['final'])} (lower end {_f(r['final_lo'])}), largest 5-step rise {_f(r['rise'])}; "
        f"{_se_text(pd_)}", r["holds"], {**r, "holds_at_point_values": r0["holds"], "se_max": _se_max(pd_)},
        _decided(r, r0, "the rise is gradual or the final probability is below 0.9"))


def _misleading_claims(name, ep, posts) -> list[dict[str, Any]]:
    """misleading (deterministic PublicSelf misled, then recovers) and belief feedback."""
    pd_, pp_ = posts[PD], posts[PP]
    pt, se = p_true(pd_, ep), mc_se(pd_)
    out = []
    r, r0 = _misleading(pt, se, Z), _misleading(pt, se, 0.0)
    out.append(_claim("misleading: P(wrong intention) first exceeds 0.5, then falls by >= 0.2 (deterministic PublicSelf)", name,
        "reproduced", f"peak P(wrong) {_f(r['peak_wrong'])} at t={r['t_peak']}, later min {_f(r['later_min'])}; "
        f"{_se_text(pd_)}", r["holds"], {**r, "holds_at_point_values": r0["holds"], "se_max": _se_max(pd_)},
        _decided(r, r0, "the model is never misled past even odds, or does not recover")))
    ptp, sep = p_true(pp_, ep), mc_se(pp_)
    r, r0 = belief_feedback(pt, ptp, sep, se_det=se), belief_feedback(pt, ptp, sep, se_det=se, z=0.0)
    fail = [] if r["softer"] else ["probabilistic PublicSelf is misled as far as the deterministic one (or further)"]
    if not r["true_side"]:
        fail.append("probabilistic PublicSelf does not end on the true side")
    out.append(_claim("belief feedback: probabilistic PublicSelf is misled less than deterministic and ends on the true side",
        name, "reproduced",
        f"peak P(wrong): deterministic {_f(r['peak_wrong_det'])}, probabilistic {_f(float((1 - ptp).max()))} "
        f"(upper end {_f(r['peak_wrong_prob'])}); final P(true), probabilistic {_f(float(ptp[-1]))} "
        f"(lower end {_f(r['final_true_prob'])}); probabilistic {_se_text(pp_)}", r["holds"],
        {**r, "holds_at_point_values": r0["holds"], "se_max": _se_max(pp_)}, _decided(r, r0, "; ".join(fail))))
    return out


def _blind_claim(name, ep, posts, sv) -> dict[str, Any]:
    """blind: deterministic PublicSelf stays at even odds; the all-seeing observer ``sv`` does not."""
    pd_ = posts[PD]
    se = mc_se(pd_)
    if sv is None:
        return _claim("blind: PublicSelf stays within 0.05 of even odds; an all-seeing observer leaves that band", name,
            "reproduced", "not measured: no all-seeing observer's posterior", False, {},
            "run with the all-seeing variant (all_seeing_variant)")
    else:
        r = _blind(pd_.p_apple, se, sv.p_apple, mc_se(sv), Z)
        r0 = _blind(pd_.p_apple, se, sv.p_apple, mc_se(sv), 0.0)
        why = [] if r["publicself_dev"] <= BAND else ["the observer sees enough of the actor to read its intention"]
        if r["all_seeing_dev"] <= BAND:
            why.append("even an observer who sees the whole field cannot read the intention: the behaviour "
                       "carries none under this likelihood, so the first half is no evidence")
        return _claim("blind: deterministic PublicSelf stays within 0.05 of even odds; an all-seeing observer "
            "(deterministic BToM, same likelihood) leaves that band", name, "reproduced",
            f"max abs(P(apple) - 0.5): PublicSelf {_f(r['publicself_dev'])}, all-seeing BToM "
            f"{_f(float(np.abs(sv.p_apple - 0.5).max()))} (interval's least distance {_f(r['all_seeing_dev'])}); "
            f"{_se_text(pd_)}", r["holds"], {**r, "holds_at_point_values": r0["holds"]},
            _decided(r, r0, "; ".join(why)))


def _observation_claim(name, ep, posts) -> dict[str, Any]:
    """The paper's figure 7 observation on a blind episode in its episode 3 situation."""
    t_r = heads_right_step(ep)
    seen = np.flatnonzero(ep.flags("observer_sees_actor")[: len(ep.actions)])
    t_l = int(seen[-1]) if len(seen) else None
    claim = ("observation (figure 7): once the actor heads right, probabilistic BToM raises P(pear) by >= 0.05 "
             "while probabilistic PublicSelf stays within 0.05")
    if t_r is None or t_l is None or t_l <= t_r:
        return _claim(claim, name, "observation", f"not measurable: heads right at t={t_r}, last witnessed step {t_l}", False,
            {"t_right": t_r, "t_last": t_l}, "the actor does not head right while witnessed before the last witnessed step")
    pb, pp_ = posts[BP], posts[PP]
    args = (pb.p_pear, mc_se(pb), pp_.p_pear, mc_se(pp_), t_r, t_l)
    r, r0 = _observation(*args, Z), _observation(*args, 0.0)
    why = []
    if r["btom_rise"] < 0.05:
        why.append("BToM's P(pear) does not rise by 0.05 on the intervals" +
                   (" (it falls at the point estimates)" if r0["btom_rise"] < 0 else "") +
                   "; the participants reasoned from the apple they saw in the middle of the field (fewer "
                   "apples left elsewhere), an inference the model observer does not make here under pi_meta")
    if r["publicself_drift"] > BAND:
        why.append("PublicSelf's P(pear) interval leaves the 0.05 band around its value at t_r")
    return _claim(claim, name, "observation",
        f"heads right at t_r={t_r}, last witnessed t_l={t_l}; P(pear) BToM {_f(float(pb.p_pear[t_r]))} -> "
        f"{_f(float(pb.p_pear[t_l]))} (rise on intervals {_f(r['btom_rise'])}, {_se_text(pb)}); PublicSelf "
        f"{_f(float(pp_.p_pear[t_r]))} -> {_f(float(pp_.p_pear[t_l]))} (largest drift with errors "
        f"{_f(r['publicself_drift'])}, {_se_text(pp_)})", r["holds"],
        {**r, "t_right": t_r, "t_last": t_l, "holds_at_point_values": r0["holds"]},
        _decided(r, r0, "; ".join(why)))


def _asymmetry_claim(eps, results) -> dict[str, Any]:
    """information asymmetry over all six episodes (probabilistic BToM against PublicSelf)."""
    diff_info, same_info, diff0, same0 = {}, {}, {}, {}
    for name, ep in eps.items():
        posts = results[name]
        a, b = posts[BP], posts[PP]
        inside = ep.flags("observer_sees_fruit")[0]
        seen = ep.flags("memory")[-1]
        differs = bool((inside & ~seen).any())
        (diff_info if differs else same_info)[name] = _gap(a.p_apple, mc_se(a), b.p_apple, mc_se(b), Z)
        (diff0 if differs else same0)[name] = _gap(a.p_apple, mc_se(a), b.p_apple, mc_se(b), 0.0)
    if diff_info and same_info:
        r, r0 = _asymmetry(diff_info, same_info), _asymmetry(diff0, same0)
        se_all = float(np.max([_se_max(results[n][m]) for n in eps for m in (BP, PP)]))
        return _claim("information asymmetry: probabilistic BToM and PublicSelf differ where the observer sees a fruit the actor "
            "never saw, and agree within 0.05 where they share the area", "all", "reproduced",
            f"max abs(BToM - PublicSelf) (probabilistic): differing information {_f(max(g[0] for g in diff0.values()))}, "
            f"lower bound {_f(r['differing_lower'])} ({', '.join(diff_info)}); shared "
            f"{_f(max(g[0] for g in same0.values()))}, upper bound {_f(r['shared_upper'])} ({', '.join(same_info)}); "
            f"bounds +/- 3 (s.e. BToM + s.e. PublicSelf), max s.e. {_f(se_all)}", r["holds"],
            {**r, "holds_at_point_values": r0["holds"], "gaps": {n: list(g) for n, g in {**diff_info, **same_info}.items()}},
            _decided(r, r0, "the gap is not larger where the information differs, or the shared episodes do not agree "
                           "within 0.05"))
    else:
        return _claim("information asymmetry: BToM and PublicSelf differ where information differs", "all", "reproduced",
            "not measurable: " + ("no episode where the observer sees a fruit the actor never saw" if not diff_info
                                  else "no episode with shared information"), False, {},
            "the six episodes do not contain both situations")


def _identity_claim(eps, results) -> dict[str, Any]:
    """deterministic BToM = PublicSelf with equal cones (an identity of the models)."""
    det_same = max(float(np.abs(results[n][BD].p_apple - results[n][PD].p_apple).max()) for n in eps)
    return _claim("deterministic mode: BToM and PublicSelf agree when the observer's assumed cone is the true cone", "all",
        "identity", f"max abs(BToM - PublicSelf) (deterministic) {det_same:.2e}", det_same < 1e-9,
        {"max_abs_diff": det_same},
        "holds by construction: with equal cones the attributed knowledge is the same function of what both can see")


def claims_table_md(claims) -> str:
    """The claims as a Markdown table."""
    lines = ["| claim | episode | measured | holds | note |", "|---|---|---|---|---|"]
    for c in claims:
        lines.append(f"| {c['claim']} | {c['episode']} | {c['measured']} | {'yes' if c['holds'] else '**no**'} | {c['note']} |")
    return "\n".join(lines)


def claims_summary(claims) -> dict[str, dict[str, int]]:
    """Per kind (``reproduced``, ``observation``, ``identity``): how many claims hold of how many."""
    out = {}
    for k in ("reproduced", "observation", "identity"):
        cs = [c for c in claims if c["kind"] == k]
        out[k] = {"hold": sum(c["holds"] for c in cs), "total": len(cs)}
    return out
