"""An observer unsure of the actor's perception: the assumed view cone as a static latent.

The models attribute to the actor a view cone the observer assumes (``WorldConfig.assumed_fov_deg``,
90 degrees by default, the true cone's). An observer who does not know how wide the actor sees
holds a prior over the cone's angle and infers it with the intention. The angle is static and
discrete, so the joint posterior is a ratio of evidences: with ``Z_c,t`` the marginal likelihood of
what the subject saw up to step ``t`` under angle ``c``,

    P(c | data_0:t) = prior_c Z_c,t / sum_c' prior_c' Z_c',t,
    P(pear | data_0:t) = sum_c P(c | data_0:t) P(pear | data_0:t, c),

exactly (Bayesian model averaging over a static latent; each term is the package's own inference
under that angle, on the episode replayed with it: the poses do not depend on the assumed cone).

The prior, stated before any run: the angle is one of :data:`FOVS` = 45, 90, 135, 180 degrees,
equally likely; the view range stays the world's. The true cone is 90 degrees.

With exact enumeration the answer is exact (error 0). With SIS each angle is run with ``seeds``
independent seeds and the mixture's error is the spread of the seeds' mixtures (the standard error
of their mean, times Student's ``t_{S-1}(0.99865) / 3`` so that three of them are a 99.73% interval),
which cannot vanish while the runs disagree.

:func:`figure7` asks whether the paper's figure-7 observation (once the actor heads right,
probabilistic BToM raises P(pear) by >= 0.05 while probabilistic PublicSelf stays within 0.05 of
its value) holds for such observers on the blind episode.

    python -m ppl_publicself.paper.cone
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np

from .. import inference, models
from ..errors import InputError
from ..inference._forward import _t_factor  # the replicates' factor, for the seeds

__all__ = ["FOVS", "with_assumed_fov", "cone_latent", "figure7"]

#: the angles (degrees) of the assumed view cone the unsure observer considers, with a uniform prior
FOVS = (45.0, 90.0, 135.0, 180.0)


def with_assumed_fov(episode, fov_deg: float):
    """The episode replayed in its world with the observer's assumed cone ``fov_deg`` wide (the
    actions, poses and the actor's own cone unchanged)."""
    from ..world import replay

    cfg = dataclasses.replace(episode.config, assumed_fov_deg=float(fov_deg))
    return replay(episode.scenario, episode.actions, cfg, target=episode.target, policy=episode.policy,
                  seed=episode.seed)


def cone_latent(episode, perspective: str, *, fovs=FOVS, prior=None, belief: str = "probabilistic", engine=None,
                seeds=(0, 1, 2, 3, 4), **model_kw) -> dict:
    """The unsure observer's posterior (see the module doc) for ``perspective`` (``btom`` or
    ``publicself``: the actor's model of that observer). ``engine``: an inference engine (default
    exact enumeration); a seeded one (SIS) is run once per seed in ``seeds``.

    Returns ``p_pear`` (T,), ``se`` (T,), ``p_fov`` (T, C): P(angle | data so far), ``per_fov`` (C, T):
    P(pear) under each angle, and ``fovs``, ``prior``."""
    fovs = tuple(float(f) for f in fovs)
    if not fovs or not all(math.isfinite(f) and 0 < f < 360 for f in fovs):
        raise InputError("fovs", fovs, "angles in degrees in (0, 360), at least one")
    prior = np.full(len(fovs), 1.0 / len(fovs)) if prior is None else np.asarray(prior, float)
    if prior.shape != (len(fovs),) or not np.all(np.isfinite(prior)) or (prior < 0).any() or prior.sum() <= 0:
        raise InputError("prior", prior, f"{len(fovs)} finite weights >= 0 with a positive sum, one per angle")
    prior = prior / prior.sum()
    engine = engine if engine is not None else inference.Enumeration(draws=0)
    seeded = hasattr(engine, "seed") and not isinstance(engine, inference.Enumeration)
    runs = seeds if seeded else (None,)
    if seeded and len(runs) < 2:
        raise InputError("seeds", seeds, "two or more seeds: the error of an approximate mixture is their spread")
    spec = models.make(perspective, belief=belief, **model_kw)
    eps = [with_assumed_fov(episode, f) for f in fovs]
    mixes, per_run = [], []
    for s in runs:
        eng = dataclasses.replace(engine, seed=s) if seeded else engine
        posts = [inference.infer(e, spec, eng) for e in eps]
        logz = np.stack([p.log_evidence for p in posts]) + np.log(np.where(prior > 0, prior, 1.0))[:, None]
        logz = np.where(prior[:, None] > 0, logz, -np.inf)
        w = np.exp(logz - logz.max(0))
        w = w / w.sum(0)
        pc = np.stack([p.p_pear for p in posts])
        mixes.append((w * pc).sum(0))
        per_run.append((w.T, pc))
    m = np.stack(mixes)
    p = m.mean(0)
    se = np.zeros_like(p) if len(runs) == 1 else m.std(0, ddof=1) / math.sqrt(len(runs)) * _t_factor(len(runs))
    return {"p_pear": p, "se": np.minimum(se, 0.5), "p_fov": np.mean([r[0] for r in per_run], 0),
            "per_fov": np.mean([r[1] for r in per_run], 0), "fovs": fovs, "prior": prior}


def figure7(episode_name: str = "blind_pi_a", *, fovs=FOVS, btom_engine=None, publicself_engine=None,
            seeds=(0, 1, 2, 3, 4)) -> dict:
    """The figure-7 observation for observers unsure of the cone: BToM exact, PublicSelf by SIS
    (defaults) over ``seeds``. Returns the claim's numbers (``btom_rise``, ``publicself_drift``,
    ``holds``, on the 3-error intervals and at the point values), the steps and both mixtures."""
    from .claims import BAND, Z, _observation, heads_right_step
    from .episodes import shipped_episode

    ep = shipped_episode(episode_name)
    t_r = heads_right_step(ep)
    seen = np.flatnonzero(ep.flags("observer_sees_actor")[: len(ep.actions)])
    t_l = int(seen[-1]) if len(seen) else None
    b = cone_latent(ep, "btom", fovs=fovs, engine=btom_engine)
    pub = cone_latent(ep, "publicself", fovs=fovs, seeds=seeds,
                      engine=publicself_engine if publicself_engine is not None else inference.SIS(draws=0))
    out = {"episode": episode_name, "t_right": t_r, "t_last": t_l, "btom": b, "publicself": pub, "band": BAND}
    if t_r is None or t_l is None or t_l <= t_r:
        out.update(holds=False, measurable=False)
        return out
    args = (b["p_pear"], b["se"], pub["p_pear"], pub["se"], t_r, t_l)
    r, r0 = _observation(*args, Z), _observation(*args, 0.0)
    out.update(measurable=True, holds=r["holds"], btom_rise=r["btom_rise"], publicself_drift=r["publicself_drift"],
               holds_at_point_values=r0["holds"], btom_rise_point=r0["btom_rise"],
               publicself_drift_point=r0["publicself_drift"])
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episode", default="blind_pi_a")
    args = ap.parse_args(argv)
    r = figure7(args.episode)
    print(f"{r['episode']}: heads right at t={r['t_right']}, last witnessed t={r['t_last']}; cone prior uniform over "
          f"{', '.join(f'{f:g}' for f in FOVS)} degrees")
    for who in ("btom", "publicself"):
        x = r[who]
        print(f"  {who}: P(pear) " + " ".join(f"{v:.3f}" for v in x["p_pear"]) + f"; max se {x['se'].max():.3f}")
        print("    P(angle) at the end: " + ", ".join(f"{f:g}: {w:.3f}" for f, w in zip(x["fovs"], x["p_fov"][-1])))
    if r["measurable"]:
        print(f"  BToM rise on intervals {r['btom_rise']:.3f} (point {r['btom_rise_point']:.3f}); PublicSelf drift with "
              f"errors {r['publicself_drift']:.3f} (point {r['publicself_drift_point']:.3f}); holds: {r['holds']} "
              f"(at the point values: {r['holds_at_point_values']})")


if __name__ == "__main__":
    main()
