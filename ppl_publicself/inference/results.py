"""Step-by-step posteriors of a theory-of-mind model on one episode."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..world.config import INTENTIONS, SIDES


__all__ = ["Posterior"]


@dataclass
class Posterior:
    """What a model infers at each step ``t`` (after seeing action ``t``, if it sees it).

    Arrays have one row per step. ``p_intention[:, 0]`` is P(apple), ``[:, 1]`` P(pear).
    ``se[t]`` is the Monte Carlo standard error of ``p_intention[t]`` (0 for exact enumeration;
    for SIS the jackknife over independent replicate populations, the largest over P(apple) and,
    with a rationality grid, each P(rationality); with a shared population its genealogy's); ``unresolved[t]`` marks the steps whose ``se`` stayed above the engine's
    ``target_error`` and the ``flag_after`` steps after each (see :class:`~ppl_publicself.inference.SIS`), ``particles[t]`` the SIS particles of the run that step's answer comes from and
    ``islands_eff[t]`` the effective number of replicates behind it and ``states[t]`` the number of
    distinct weighted states held at ``t`` (a state of exchangeable fruits stands for all its orderings). ``p_known[t, f]`` is the probability that the actor knows fruit ``f`` (scenario order) in the
    belief the model attributes. ``p_kind_side[t, k, s]`` is the probability that some fruit of
    kind ``k`` lies on side ``s`` (0 left, 1 right) outside the observer's area, in the subject's
    model of the layout. ``ess`` is the effective sample size before any resampling at that step
    (NaN for exact enumeration); ``log_evidence`` the log marginal likelihood of the actions seen so far.
    ``actions[t]`` is the episode's action ``t`` (the subject saw it where ``action_observed[t]``).
    ``meta`` records the engine, its settings, the model's settings, the steps where the sampler
    resampled and, from :func:`~ppl_publicself.inference.infer`, the episode (``meta["episode"]``).

    With the intentionality latents on (``ModelSettings.rationality_grid``, ``epsilon``):
    ``p_rationality[t, g]`` is P(the actor's rationality is ``meta["rationality_grid"][g]``) and
    ``p_goal_directed[t]`` P(action ``t`` served the intention rather than the policy with no
    intention), both given what the subject saw up to ``t`` (``p_goal_directed`` is the prior
    ``1 - epsilon`` where the subject has no evidence of action ``t``). Without them
    ``p_rationality`` is a column of ones and ``p_goal_directed`` ones.
    """

    perspective: str
    belief: str
    engine: str
    p_intention: np.ndarray
    p_known: np.ndarray
    p_kind_side: np.ndarray
    ess: np.ndarray
    log_evidence: np.ndarray
    action_observed: np.ndarray
    witnessed: np.ndarray
    fruit_kinds: tuple[str, ...]
    se: np.ndarray | None = None
    states: np.ndarray | None = None
    draws: dict[str, np.ndarray] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)
    actions: np.ndarray | None = None
    p_rationality: np.ndarray | None = None
    p_goal_directed: np.ndarray | None = None
    unresolved: np.ndarray | None = None
    particles: np.ndarray | None = None
    islands_eff: np.ndarray | None = None
    #: posterior means of the model's other summaries (e.g. a nested model's ``attentive``), by name
    extra: dict[str, np.ndarray] = field(default_factory=dict)

    @classmethod
    def from_records(cls, model, engine, rec, draws) -> "Posterior":
        import torch

        ev = model.evidence
        kinds = tuple(("apple", "pear")[int(k)] for k in ev.kinds)
        d = {}
        if draws["intention"]:
            d = {"intention": torch.stack(draws["intention"], 1).numpy(),
                 "known": torch.stack(draws["known"], 1).numpy()}
        means = {k: torch.stack([m[k] for m in rec["means"]]).numpy() for k in rec["means"][0]} if rec["means"] else {}
        meta = {"engine": getattr(engine, "name", type(engine).__name__),
                "settings": {k: v for k, v in vars(engine).items() if not k.startswith("_")},
                "likelihood": repr(model.settings.likelihood), "rationality": model.settings.rationality,
                "prior": tuple(model.settings.prior),
                "p_detect": model.settings.p_detect, "q_away": model.settings.q_away,
                "resampled": rec["resampled"]}
        st = model.settings
        for k in ("rationality_grid", "rationality_prior", "epsilon", "situation_prior", "situation_weight",
                  "edge_actions", "away_rule"):
            if hasattr(st, k):
                meta[k] = getattr(st, k)
        p_rat = torch.stack(rec["p_rationality"]).numpy() if rec.get("p_rationality") else None
        p_goal = np.array(rec["p_goal_directed"]) if rec.get("p_goal_directed") else None
        return cls(model.settings.perspective, model.settings.belief, meta["engine"],
                   torch.stack(rec["p_intention"]).numpy(), means["known"], means["kind_side"], np.array(rec["ess"]), np.array(rec["log_evidence"]),
                   ev.action_observed.numpy(), ev.witnessed.numpy(), kinds, np.array(rec["se"]),
                   np.array(rec["states"]), d, meta, ev.actions.numpy(), p_rat, p_goal,
                   np.array(rec.get("unresolved", [False] * len(rec["se"])), dtype=bool),
                   np.array(rec["particles"]) if rec.get("particles") else None,
                   np.array(rec["islands_eff"], dtype=float) if rec.get("islands_eff") else None,
                   {k: v for k, v in means.items() if k not in ("known", "kind_side")})

    # ------------------------------------------------------------------ views
    @property
    def t(self) -> np.ndarray:
        return np.arange(len(self.p_intention))

    @property
    def p_apple(self) -> np.ndarray:
        return self.p_intention[:, 0]

    @property
    def p_pear(self) -> np.ndarray:
        return self.p_intention[:, 1]

    def __len__(self) -> int:
        return len(self.p_intention)

    @property
    def mc_se(self) -> np.ndarray:
        """Monte Carlo standard error of P(apple) (and of P(pear)) per step; 0 where exact, NaN
        where the engine gave none (a result made without one, e.g. read from an old CSV)."""
        return self.se if self.se is not None else np.full(len(self), np.nan)

    @property
    def unresolved_steps(self) -> np.ndarray:
        """Boolean per step: the engine could not bring the standard error under its ``target_error``
        within its budget, or the step is one of the ``flag_after`` steps after such a step (SIS;
        never for exact enumeration). Do not read such a step as decided."""
        u = self.unresolved
        return np.zeros(len(self), bool) if u is None or len(u) != len(self) else np.asarray(u, bool)

    @property
    def n_states(self) -> np.ndarray:
        return self.states if self.states is not None else np.full(len(self), -1)

    def interval(self, z: float = 3.0) -> tuple[np.ndarray, np.ndarray]:
        """``P(apple) -/+ z * se``, clipped to [0, 1] (exact answers give a zero-width interval)."""
        from .._checks import real

        z = real("z", z, "a finite number >= 0 of standard errors", lo=0.0)
        se = np.nan_to_num(self.mc_se, nan=0.0)
        return np.clip(self.p_apple - z * se, 0, 1), np.clip(self.p_apple + z * se, 0, 1)

    def to_dataframe(self):
        """One row per step: ``t, p_apple, p_pear, se`` (Monte Carlo standard error), ``ess, states,
        log_evidence, observed``, ``unresolved`` (1 where the engine could not bring ``se`` under its
        target; see :attr:`unresolved_steps`), ``particles`` (SIS: the budget the step's answer
        comes from), the attributed knowledge ``p_known_<f>_<kind>`` and ``p_<kind>_<side>``, and
        ``mean_<name>`` for each other per-step summary the model reports (:attr:`extra`)."""
        import pandas as pd

        cols: dict[str, Any] = {"t": self.t, "p_apple": self.p_apple, "p_pear": self.p_pear, "se": self.mc_se,
                                "ess": self.ess, "states": self.n_states,
                                "log_evidence": self.log_evidence, "observed": self.action_observed.astype(int),
                                "unresolved": self.unresolved_steps.astype(int)}
        if self.particles is not None and len(self.particles) == len(self):
            cols["particles"] = np.asarray(self.particles, dtype=np.int64)
        for f, k in enumerate(self.fruit_kinds):
            cols[f"p_known_{f}_{k}"] = self.p_known[:, f]
        for k, kind in enumerate(("apple", "pear")):
            for s, side in enumerate(SIDES):
                cols[f"p_{kind}_{side}"] = self.p_kind_side[:, k, s]
        grid = self.meta.get("rationality_grid")
        if grid is not None and self.p_rationality is not None:
            for g, beta in enumerate(grid):
                cols[f"p_rationality_{beta:g}"] = self.p_rationality[:, g]
        if self.meta.get("epsilon", 0.0) and self.p_goal_directed is not None:
            cols["p_goal_directed"] = self.p_goal_directed
        for name, v in (self.extra or {}).items():  # a model's other summaries, one number per step
            if np.ndim(v) == 1:
                cols[f"mean_{name}"] = v
        return pd.DataFrame(cols)

    def to_csv(self, path: str | os.PathLike) -> None:
        """Write :meth:`to_dataframe` as CSV (through :mod:`ppl_publicself.output`: atomic, regular files only)."""
        from ..output import write_text

        write_text(path, self.to_dataframe().to_csv(index=False, float_format="%.9g"))

    def summary(self):
        """P(intention) per step as a pandas DataFrame in :func:`arviz.summary`'s layout (rows
        ``p_intention[t, apple]``, ``p_intention[t, pear]``) with the sampler's own diagnostics.

        ``mean`` is the posterior probability (exact for enumeration, the weighted estimate for
        SIS), ``to_inference_data().probabilities["p_intention"]``; ``mcse_mean`` its Monte Carlo standard error
        (:attr:`mc_se`; 0 where exact); ``ess`` the sampler's effective sample size at the step
        (:attr:`ess`, before any resampling; NaN for exact enumeration), ``states`` the weighted
        states held, ``resampled`` whether the sampler resampled at the step and ``observed``
        whether the subject saw the step's action. ArviZ's own ``sd``, ``hdi``, ``mcse``,
        ``ess_bulk`` and ``r_hat`` describe a sample: ``az.summary(self.to_inference_data())``
        computes them on the equal-weight draws of the ``posterior`` group (see
        :meth:`to_inference_data`), where they count the draws, not the sampler's precision."""
        import pandas as pd

        T = len(self)
        resampled = self.meta.get("resampled")
        rs = np.asarray(resampled, dtype=bool) if resampled is not None and len(resampled) == T else None
        rows = {"mean": self.p_intention.reshape(-1),
                "mcse_mean": np.repeat(self.mc_se, 2), "ess": np.repeat(self.ess, 2),
                "states": np.repeat(self.n_states, 2)}
        if rs is not None:
            rows["resampled"] = np.repeat(rs, 2)
        rows["observed"] = np.repeat(self.action_observed.astype(bool), 2)
        rows["unresolved"] = np.repeat(self.unresolved_steps, 2)
        index = [f"p_intention[{t}, {i}]" for t in range(T) for i in INTENTIONS]
        return pd.DataFrame(rows, index=index)

    def to_inference_data(self, *, draws: bool = True, predictive=None, chains=()):
        """The posterior as an ArviZ ``InferenceData``: equal-weight draws in ``posterior`` (so
        ``az.summary``, ``az.plot_forest``, ``az.plot_posterior`` and ``az.plot_trace`` read a
        sample), and the exact numbers beside it, nothing approximated.

        Coordinates: ``chain``, ``draw``, ``step`` 0..T-1, ``observed_step`` (the steps whose
        action the subject saw), ``intention`` apple/pear, ``fruit`` ``<f>_<kind>``, ``kind``
        apple/pear, ``side`` left/right (and ``rationality``, the grid, where the model has one).

        * ``posterior`` (chain, draw, ...; only with ``draws`` and where the engine kept draws, its
          ``draws`` setting, default 200): ``apple`` (step) 1 where the draw's intention is apple,
          0 where it is pear, and ``known`` (step, fruit) 1 where the draw has the actor know
          fruit ``f``. Each step's draws are resampled independently from the sampler's weighted
          states at that step (a draw is not one trajectory across steps), so the mean of
          ``apple`` at a step estimates P(apple) with binomial error ``sqrt(p (1 - p) / draws)``
          on top of the sampler's own. ArviZ's ``mcse_*`` and ``ess_*`` of these count the draws;
          the sampler's precision is ``sample_stats.mc_se`` and ``sample_stats.ess``. ``r_hat``
          needs two chains or more (see ``chains``). A quantity whose draws all agree (a
          probability of 0 or 1) has no spread: ArviZ's summary gives it NaN diagnostics and
          numpy warns while computing them.
        * ``probabilities`` (chain, step, ...): ``p_intention`` (step, intention), the posterior
          probabilities bit for bit, ``p_known`` (step, fruit), ``p_kind_side`` (step, kind, side),
          and with the intentionality latents ``p_rationality`` (step, rationality) and
          ``p_goal_directed`` (step). They are no sample (no ``draw`` dimension, so ArviZ's summary
          does not read them): ``idata.probabilities["p_intention"].sel(intention="apple")`` is
          P(apple) per chain and step, and :meth:`summary` tabulates it with the sampler's
          diagnostics.
        * ``sample_stats`` (chain, step; the sampler's, one value per step, not per draw): ``ess``
          (effective sample size before any resampling, NaN exact), ``mc_se`` (Monte Carlo standard
          error of P(apple), and of P(pear); 0 exact), ``log_evidence`` (log marginal likelihood
          of what the subject saw up to the step), ``log_evidence_increment`` (that of the step
          alone), ``unresolved``, and ``states``, ``particles`` and ``resampled`` where the
          posterior records them.
        * ``observed_data`` (observed_step): ``action``, the action the subject saw at each of its
          observed steps (0..4: the indices of ``world.config.ACTIONS``; the steps it did not see
          are not in the coordinate, with no sentinel value).
        * ``constant_data`` (step): ``action_observed`` (the subject saw the step's action) and
          ``witnessed`` (it saw the actor's pose).
        * ``posterior_predictive`` (chain, draw, observed_step; only with ``predictive``):
          ``action``, simulated actions at the observed steps, in ``observed_data``'s layout, so
          ``az.plot_ppc(idata)`` compares them with the actions seen. Give an array of action
          indices shaped ``(draws, T)`` or ``(chains, draws, T)`` (-1, or anything, at the steps
          the subject does not see: only the observed columns are kept), or already shaped
          ``(..., n_observed)``: e.g. ``models.predictive_actions(spec, episode)[1]``, what the
          subject expects the actor to do at each step given what it saw before (exact; small
          worlds). The engines do not simulate actions themselves (``predictive=True`` says so).

        ``chains``: other posteriors of the same episode and model to stack as chains 1, 2, ...
        after this one (:func:`~ppl_publicself.inference.infer_chains` runs an engine with seeds
        ``seed, seed + 1, ...``; :func:`chains_to_inference_data` takes the list). SIS chains from
        different seeds are independent runs of the sampler, so ArviZ's ``r_hat`` and between-chain
        spread show its Monte Carlo disagreement. Enumeration is exact: its chains differ only in
        the draws taken from the same probabilities, and one chain is the honest export.

        ``attrs`` (of the object and of each group) name the model (perspective, belief,
        likelihood, rationality, prior, p_detect, q_away), the engine, its settings (JSON) and
        seed (``chain_seeds`` with several chains), the episode where known (name, policy, seed,
        target, type) and the package version (``inference_library_version``)."""
        others = [chains] if isinstance(chains, Posterior) else chains
        try:
            posts = [self, *others]
        except TypeError:
            from ..errors import InputError

            raise InputError("chains", chains, "a sequence of Posterior of the same episode and model "
                             "(inference.infer_chains)") from None
        from .arviz import chains_to_inference_data

        return chains_to_inference_data(posts, draws=draws, predictive=predictive)


    def plot(self, ax=None, label: str | None = None, **kw):
        """Draw P(apple) and P(pear) against the step, with a band of three Monte Carlo standard
        errors where the engine is approximate (shading steps the subject did not see)."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(6, 3))
        lab = label or f"{self.perspective} ({self.belief})"
        color = kw.pop("color", "tab:red")
        ax.plot(self.t, self.p_apple, color=color, label=f"{lab}: P(apple)", **kw)
        se = np.nan_to_num(self.mc_se, nan=0.0)
        if (se > 0).any():
            lo, hi = self.interval(3.0)
            ax.fill_between(self.t, lo, hi, color=color, alpha=0.25, lw=0, label="P(apple) +/- 3 MC s.e.")
        ax.plot(self.t, self.p_pear, color="tab:olive", ls="--", label=f"{lab}: P(pear)")
        bad = np.flatnonzero(self.unresolved_steps)
        if len(bad):
            why = "s.e. above the target, or just after such a step" + (
                ", or the pooled runs disagree" if "pooled" in self.meta else "")
            ax.scatter(self.t[bad], self.p_apple[bad], marker="x", color="k", s=20, zorder=5, label=f"unresolved ({why})")
        for t in np.flatnonzero(~self.action_observed.astype(bool)):
            ax.axvspan(t - 0.5, t + 0.5, color="0.9", lw=0)
        ax.set(xlabel="step t", ylabel="probability", ylim=(-0.02, 1.02))
        ax.legend(fontsize=7, loc="best")
        return ax
