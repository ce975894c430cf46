"""The ArviZ export of posteriors (:meth:`~ppl_publicself.inference.Posterior.to_inference_data`): equal-weight draws in
``posterior``, the exact probabilities in ``probabilities``, the sampler's diagnostics, the data;
several runs as chains (:func:`infer_chains`, :func:`chains_to_inference_data`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import InputError
from ..world.config import ACTIONS, INTENTIONS, SIDES

__all__ = ["chains_to_inference_data"]


def chains_to_inference_data(posteriors, *, draws: bool = True, predictive=None):
    """Posteriors of one episode and model (e.g. :func:`infer_chains`) as one ArviZ
    ``InferenceData``, posterior ``i`` as chain ``i``; the layout is
    :meth:`Posterior.to_inference_data`'s. The posteriors must agree on the episode (steps,
    fruits, actions, what the subject saw), the model and the number of draws kept."""
    import warnings

    with warnings.catch_warnings():  # ArviZ 0.23 announces its 1.0 refactor on import
        warnings.simplefilter("ignore", FutureWarning)
        import arviz as az

    try:
        posts = [posteriors] if _is_posterior(posteriors) else list(posteriors)
    except TypeError:
        posts = []
    if not posts or not all(_is_posterior(p) for p in posts):
        raise InputError("posteriors", [type(p).__name__ for p in posts] if posts else posteriors,
                         "a non-empty sequence of Posterior (inference.infer_chains)")
    _check_chains(posts)
    first = posts[0]
    seen = first.action_observed.astype(bool)
    coords: dict[str, Any] = {"chain": np.arange(len(posts)), "step": first.t, "observed_step": np.flatnonzero(seen),
                              "intention": list(INTENTIONS),
                              "fruit": [f"{f}_{k}" for f, k in enumerate(first.fruit_kinds)],
                              "kind": list(INTENTIONS), "side": list(SIDES)}
    ex = _Export(posts, coords)
    groups = {}
    if draws:
        groups.update(ex.posterior())
    groups["probabilities"] = ex.probabilities()
    groups["sample_stats"] = ex.sample_stats()
    groups.update(ex.data(predictive))
    return az.InferenceData(attrs=ex.attrs, **groups)


def _is_posterior(p) -> bool:
    """Whether ``p`` is a :class:`~ppl_publicself.inference.Posterior` (by what the export reads)."""
    return all(hasattr(p, k) for k in ("p_intention", "p_known", "p_kind_side", "action_observed", "draws"))


def _check_chains(posts: list) -> None:
    first = posts[0]
    T = len(first)
    for i, p in enumerate(posts[1:], 1):
        same = (len(p) == T and p.fruit_kinds == first.fruit_kinds
                and (p.perspective, p.belief, p.engine) == (first.perspective, first.belief, first.engine)
                and np.array_equal(p.action_observed, first.action_observed)
                and np.array_equal(p.witnessed, first.witnessed)
                and (p.actions is None) == (first.actions is None)
                and (p.actions is None or np.array_equal(p.actions, first.actions))
                and p.meta.get("likelihood") == first.meta.get("likelihood")
                and repr(p.meta.get("rationality_grid")) == repr(first.meta.get("rationality_grid"))
                and (p.p_rationality is None) == (first.p_rationality is None))
        if not same:
            raise InputError(f"chains[{i}]", f"{p.perspective}/{p.belief}/{p.engine}, {len(p)} steps",
                             "chains must be posteriors of the same episode, model and engine "
                             f"(chain 0: {first.perspective}/{first.belief}/{first.engine}, {T} steps)")


class _Export:
    """The groups of one export: ``posts`` stacked as chains on ``coords``."""

    def __init__(self, posts: list, coords: dict):
        self.posts, self.coords = posts, coords
        first = posts[0]
        self.attrs = idata_attrs(first)
        if len(posts) > 1:
            self.attrs["chains"] = len(posts)
            seeds = [(p.meta.get("settings") or {}).get("seed") for p in posts]
            if all(s is not None for s in seeds):
                self.attrs["chain_seeds"] = [int(s) for s in seeds]

    def dataset(self, variables: dict, description: str):
        """``{name: (dims, values, description)}`` as a Dataset with the coordinates it uses."""
        import xarray as xr

        used = {d for dims, _, _ in variables.values() for d in dims}
        return xr.Dataset({k: xr.DataArray(np.asarray(v), dims=dims, attrs={"description": desc})
                           for k, (dims, v, desc) in variables.items()},
                          coords={k: v for k, v in self.coords.items() if k in used},
                          attrs={**self.attrs, "description": description})

    def stack(self, get) -> np.ndarray:
        return np.stack([np.asarray(get(p)) for p in self.posts])

    def posterior(self) -> dict:
        """The equal-weight draws (none where the engines kept none)."""
        posts, coords, dataset, stack = self.posts, self.coords, self.dataset, self.stack
        groups = {}
        kept = [p.draws.get("intention") is not None and "known" in p.draws for p in posts]
        if any(kept):
            n = {p.draws["intention"].shape[0] for p in posts if p.draws.get("intention") is not None}
            if not all(kept) or len(n) != 1:
                raise InputError("chains", [None if not k else p.draws["intention"].shape[0] for k, p in zip(kept, posts)],
                                 "every chain needs the same number of draws (the engines' draws setting); or "
                                 "draws=False to leave the posterior group out")
            D = n.pop()
            coords["draw"] = np.arange(D)
            groups["posterior"] = dataset(
                {"apple": (("chain", "draw", "step"), stack(lambda p: p.draws["intention"] == 0).astype(np.int8),
                           "1 where the draw's intention is apple, 0 where it is pear"),
                 "known": (("chain", "draw", "step", "fruit"), stack(lambda p: p.draws["known"]).astype(np.int8),
                           "1 where the draw has the actor know fruit f (in the belief the model attributes)")},
                f"{D} equal-weight draws per step and chain, resampled independently at each step from the sampler's "
                "weighted states: ArviZ's ess and mcse of these count the draws, not the sampler's precision; that is "
                "sample_stats.ess and sample_stats.mc_se. The exact probabilities are in the group probabilities")

        return groups

    def probabilities(self):
        """The posterior probabilities themselves."""
        posts, coords, dataset, stack, first = self.posts, self.coords, self.dataset, self.stack, self.posts[0]
        grid = first.meta.get("rationality_grid")
        probs = {"p_intention": (("chain", "step", "intention"), stack(lambda p: p.p_intention),
                                 "P(intention | what the subject saw up to the step), the posterior probability itself"),
                 "p_known": (("chain", "step", "fruit"), stack(lambda p: p.p_known),
                             "P(the actor knows fruit f) in the belief the model attributes"),
                 "p_kind_side": (("chain", "step", "kind", "side"), stack(lambda p: p.p_kind_side),
                                 "P(some fruit of the kind lies on the side, outside the observer's area)")}
        if grid is not None and first.p_rationality is not None:
            coords["rationality"] = list(grid)
            probs["p_rationality"] = (("chain", "step", "rationality"), stack(lambda p: p.p_rationality),
                                      "P(the actor's rationality is the grid value | what the subject saw up to the step)")
        if first.meta.get("epsilon", 0.0) and all(p.p_goal_directed is not None for p in posts):
            probs["p_goal_directed"] = (("chain", "step"), stack(lambda p: np.asarray(p.p_goal_directed, float)),
                                        "P(the action at the step was goal-directed | what the subject saw up to the step)")
        return dataset(probs, "the posterior probabilities themselves, one value per chain and step "
                                          "(exact for enumeration, the sampler's weighted estimate for SIS)")


    def sample_stats(self):
        """The sampler's diagnostics, per chain and step."""
        posts, dataset, stack, T = self.posts, self.dataset, self.stack, len(self.posts[0])
        st = ("chain", "step")
        stats = {"ess": (st, stack(lambda p: p.ess),
                         "the sampler's effective sample size at the step, before any resampling (NaN: exact)"),
                 "mc_se": (st, stack(lambda p: p.mc_se),
                           "Monte Carlo standard error of P(apple) (and of P(pear)) at the step (0: exact)"),
                 "log_evidence": (st, stack(lambda p: np.asarray(p.log_evidence, float)),
                                  "log marginal likelihood of what the subject saw up to the step"),
                 "log_evidence_increment": (st, stack(lambda p: np.diff(np.asarray(p.log_evidence, float), prepend=0.0)),
                                            "log marginal likelihood of what the subject saw at the step, given what it "
                                            "saw before")}
        if all(p.states is not None for p in posts):
            stats["states"] = (st, stack(lambda p: p.states).astype(np.int64),
                               "number of distinct weighted states held at the step")
        stats["unresolved"] = (st, stack(lambda p: p.unresolved_steps),
                               "the step's standard error stayed above the engine's target_error at its largest budget")
        if all(p.particles is not None and len(p.particles) == T for p in posts):
            stats["particles"] = (st, stack(lambda p: p.particles).astype(np.int64),
                                  "SIS particles of the run the step's answer comes from (the effort grew to it)")
        if all(p.meta.get("resampled") is not None and len(p.meta["resampled"]) == T for p in posts):
            stats["resampled"] = (st, stack(lambda p: p.meta["resampled"]).astype(bool),
                                  "whether the sampler resampled (or pruned) its states at the step")
        return dataset(stats, "the sampler's own diagnostics, one value per chain and step (not per "
                                         "draw)")


    def data(self, predictive) -> dict:
        """``observed_data``, ``constant_data`` and, given ``predictive``, ``posterior_predictive``."""
        import xarray as xr

        first, coords, dataset, attrs = self.posts[0], self.coords, self.dataset, self.attrs
        seen = first.action_observed.astype(bool)
        groups = {}
        names = ", ".join(f"{i} {a}" for i, a in enumerate(ACTIONS))
        if first.actions is not None and seen.any():
            groups["observed_data"] = dataset(
                {"action": (("observed_step",), np.asarray(first.actions, dtype=np.int64)[seen],
                            f"the action the subject saw at the step ({names})")},
                "the actions the subject saw, at the steps it saw them (coordinate observed_step)")
        groups["constant_data"] = dataset(
            {"action_observed": (("step",), seen, "whether the subject saw the step's action (the actor seen before "
                                 "and after it)"),
             "witnessed": (("step",), first.witnessed.astype(bool), "whether the subject saw the actor's pose at the step")},
            "what the subject could see at each step")
        if predictive is not None:
            a = predictive_array(first, predictive)
            pp_coords = {"chain": np.arange(a.shape[0]), "draw": np.arange(a.shape[1]),
                         "observed_step": coords["observed_step"]}
            groups["posterior_predictive"] = xr.Dataset(
                {"action": xr.DataArray(a, dims=("chain", "draw", "observed_step"),
                                        attrs={"description": f"simulated actions at the observed steps ({names})"})},
                coords=pp_coords, attrs={**attrs, "description": "simulated actions, in observed_data's layout"})
        return groups


def idata_attrs(post) -> dict:
    """The ``attrs`` of an export of ``post``: plain strings and numbers (netCDF attributes)."""
    import json

    from .._version import __version__

    m = post.meta
    out: dict[str, Any] = {"inference_library": "ppl_publicself", "inference_library_version": __version__,
                           "perspective": post.perspective, "belief": post.belief, "engine": post.engine}
    for k in ("likelihood", "rationality", "p_detect", "q_away"):
        if m.get(k) is not None:
            out[k] = m[k]
    if m.get("prior") is not None:
        out["prior"] = [float(x) for x in m["prior"]]
    # the intentionality latents, situation prior and edge rules, where they are on
    if m.get("rationality_grid") is not None:
        out["rationality_grid"] = [float(x) for x in m["rationality_grid"]]
        out["rationality_prior"] = [float(x) for x in m["rationality_prior"]]
    if m.get("epsilon"):
        out["epsilon"] = float(m["epsilon"])
    if m.get("situation_prior") is not None:
        out["situation_prior"], out["situation_weight"] = m["situation_prior"], float(m["situation_weight"])
    if m.get("edge_actions"):
        out["edge_actions"] = 1
    if m.get("away_rule") not in (None, "side"):
        out["away_rule"] = m["away_rule"]
    settings = m.get("settings")
    if isinstance(settings, dict):
        out["engine_settings"] = json.dumps(settings, sort_keys=True, default=repr)
        if settings.get("seed") is not None:
            out["seed"] = int(settings["seed"])
    for k, v in (m.get("episode") or {}).items():
        if v is not None:
            out[f"episode_{k}"] = v if isinstance(v, (int, float, str)) and not isinstance(v, bool) else repr(v)
    pooled = m.get("pooled")
    if pooled:  # independent runs pooled (inference.pool): how many, their seeds, where they disagree
        out["pooled_runs"] = int(pooled["runs"])
        out["pooled_seeds"] = [int(s) for s in pooled["seeds"] if s is not None]
        out["pooled_disagree_steps"] = [int(t) for t in pooled["disagree_steps"]]
    return out


def predictive_array(post, predictive) -> np.ndarray:
    """``predictive`` as ``(chains, draws, n_observed)`` action indices at the observed steps,
    or an :class:`InputError`."""
    T, seen = len(post), post.action_observed.astype(bool)
    n = int(seen.sum())
    hint = (f"an array of action indices 0..{len(ACTIONS) - 1} shaped (draws, {T}) or (chains, draws, {T}) "
            f"(-1 at the steps the subject does not see), or (..., {n}) at its {n} observed steps only, e.g. "
            "models.predictive_actions(spec, episode)[1]; or None")
    if predictive is True:
        raise InputError("predictive", predictive, "the engines do not simulate posterior-predictive actions; "
                         f"pass {hint}")
    try:
        a = np.asarray(predictive)
    except Exception:  # noqa: BLE001 - anything numpy cannot read is the caller's to fix
        raise InputError("predictive", type(predictive).__name__, hint) from None
    if a.ndim not in (2, 3) or a.shape[-1] not in (T, n) or 0 in a.shape:
        raise InputError("predictive", f"shape {a.shape}", hint)
    if a.ndim == 2:
        a = a[None]
    if a.dtype.kind not in "iu":
        raise InputError("predictive", f"dtype {a.dtype}", hint)
    if a.min() < -1 or a.max() >= len(ACTIONS):
        raise InputError("predictive", f"values {a.min()}..{a.max()}", hint)
    if a.shape[-1] == T:
        a = a[..., seen]
    if a.size and a.min() < 0:
        t = int(np.flatnonzero(seen)[np.flatnonzero((a < 0).any((0, 1)))[0]])
        raise InputError("predictive", f"-1 at step {t}", f"the subject sees the action at step {t}: "
                         f"every draw needs an action there; {hint}")
    return a.astype(np.int64)
