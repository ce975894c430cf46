"""Step-by-step posteriors of a theory-of-mind model on one episode."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["Posterior", "read_posterior_csv"]

SIDES = ("left", "right")


@dataclass
class Posterior:
    """What a model infers at each step ``t`` (after seeing action ``t``, if it sees it).

    Arrays have one row per step. ``p_intention[:, 0]`` is P(apple), ``[:, 1]`` P(pear).
    ``se[t]`` is the Monte Carlo standard error of ``p_intention[t]`` (0 for exact enumeration;
    for SIS from the run's genealogy, or from independent islands) and ``states[t]`` the number of
    distinct weighted states held at ``t`` (a state of exchangeable fruits stands for all its orderings). ``p_known[t, f]`` is the probability that the actor knows fruit ``f`` (scenario order) in the
    belief the model attributes. ``p_kind_side[t, k, s]`` is the probability that some fruit of
    kind ``k`` lies on side ``s`` (0 left, 1 right) outside the observer's area, in the subject's
    model of the layout. ``ess`` is the effective sample size before any resampling at that step
    (NaN for exact enumeration); ``log_evidence`` the log marginal likelihood of the actions seen so far.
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

    @classmethod
    def from_records(cls, model, engine, rec, draws) -> "Posterior":
        import torch

        ev = model.evidence
        kinds = tuple(("apple", "pear")[int(k)] for k in ev.kinds)
        d = {}
        if draws["intention"]:
            d = {"intention": torch.stack(draws["intention"], 1).numpy(),
                 "known": torch.stack(draws["known"], 1).numpy()}
        meta = {"engine": getattr(engine, "name", type(engine).__name__),
                "settings": {k: v for k, v in vars(engine).items() if not k.startswith("_")},
                "likelihood": repr(model.settings.likelihood), "rationality": model.settings.rationality,
                "p_detect": model.settings.p_detect, "q_away": model.settings.q_away,
                "resampled": rec["resampled"]}
        return cls(model.settings.perspective, model.settings.belief, meta["engine"],
                   torch.stack(rec["p_intention"]).numpy(), torch.stack(rec["p_known"]).numpy(),
                   torch.stack(rec["p_kind_side"]).numpy(), np.array(rec["ess"]), np.array(rec["log_evidence"]),
                   ev.action_observed.numpy(), ev.witnessed.numpy(), kinds, np.array(rec["se"]),
                   np.array(rec["states"]), d, meta)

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
        log_evidence, observed``, the attributed
        knowledge ``p_known_<f>_<kind>`` and ``p_<kind>_<side>``."""
        import pandas as pd

        cols: dict[str, Any] = {"t": self.t, "p_apple": self.p_apple, "p_pear": self.p_pear, "se": self.mc_se,
                                "ess": self.ess, "states": self.n_states,
                                "log_evidence": self.log_evidence, "observed": self.action_observed.astype(int)}
        for f, k in enumerate(self.fruit_kinds):
            cols[f"p_known_{f}_{k}"] = self.p_known[:, f]
        for k, kind in enumerate(("apple", "pear")):
            for s, side in enumerate(SIDES):
                cols[f"p_{kind}_{side}"] = self.p_kind_side[:, k, s]
        return pd.DataFrame(cols)

    def to_csv(self, path: str | os.PathLike) -> None:
        """Write :meth:`to_dataframe` as CSV (through :mod:`ppl_publicself.output`: atomic, regular files only)."""
        from ..output import write_text

        write_text(path, self.to_dataframe().to_csv(index=False, float_format="%.9g"))

    def to_inference_data(self):
        """ArviZ ``InferenceData``: equal-weight draws of the intention (0 apple, 1 pear) and of the
        attributed knowledge at every step, in the ``posterior`` group (one chain)."""
        import warnings

        with warnings.catch_warnings():  # ArviZ 0.23 announces its 1.0 refactor on import
            warnings.simplefilter("ignore", FutureWarning)
            import arviz as az

        if not self.draws:
            raise ValueError("this posterior kept no draws (run the engine with draws > 0)")
        post = {"intention": self.draws["intention"][None], "known": self.draws["known"][None].astype(np.int8)}
        return az.from_dict(posterior=post, dims={"intention": ["step"], "known": ["step", "fruit"]},
                            coords={"step": self.t, "fruit": [f"{f}_{k}" for f, k in enumerate(self.fruit_kinds)]},
                            attrs={"perspective": self.perspective, "belief": self.belief, "engine": self.engine})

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
        for t in np.flatnonzero(~self.action_observed.astype(bool)):
            ax.axvspan(t - 0.5, t + 0.5, color="0.9", lw=0)
        ax.set(xlabel="step t", ylabel="probability", ylim=(-0.02, 1.02))
        ax.legend(fontsize=7, loc="best")
        return ax


def _numbers(column):
    """A CSV column as floats, NaN where a value is not a number (integers too long for a float
    become infinite instead of raising, as pandas would)."""
    import pandas as pd

    try:
        return pd.to_numeric(column, errors="coerce")
    except (OverflowError, ValueError, TypeError):
        def one(v):
            try:
                return float(v)
            except (TypeError, ValueError, OverflowError):
                return float("nan")

        return pd.Series([one(v) for v in column], index=column.index, dtype=float)


def read_posterior_csv(path: str | os.PathLike):
    """Read a posterior CSV written by :meth:`Posterior.to_csv` (a pandas DataFrame).

    Refused with an :class:`~ppl_publicself.errors.InputError`: a missing or non-regular file,
    bytes that are not UTF-8 text (a binary file), an empty file or one without rows, missing
    columns ``t, p_apple, p_pear``, and any value in those columns (or in ``se``) that is not a
    number; ``t`` must be finite and the probabilities in [0, 1]."""
    import io

    import pandas as pd

    from ..errors import InputError

    p = Path(path)
    src = str(p)
    if p.exists() and not p.is_file():
        raise InputError("posterior", src, "is not a regular file; give a CSV written by `publicself infer`")
    if not p.is_file():
        raise InputError("posterior", src, "no such file; write one with `publicself infer ... --out FILE.csv`")
    data = p.read_bytes()
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise InputError("posterior", f"byte {e.start}", "not UTF-8 text (a binary file?); give a CSV written by "
                         "`publicself infer`", source=src) from None
    if "\x00" in text:
        raise InputError("posterior", f"byte {text.index(chr(0))}", "holds a NUL byte (a binary file?); give a CSV "
                         "written by `publicself infer`", source=src)
    try:
        df = pd.read_csv(io.StringIO(text))
    except pd.errors.EmptyDataError:
        raise InputError("posterior", src, "the file is empty; give a CSV written by `publicself infer`") from None
    except pd.errors.ParserError as e:
        raise InputError("posterior", src, f"not a readable CSV ({str(e).strip().splitlines()[-1]})") from None
    missing = [c for c in ("t", "p_apple", "p_pear") if c not in df.columns]
    if missing:
        raise InputError("columns", list(df.columns), f"a posterior CSV needs columns t, p_apple, p_pear (missing {missing})",
                         source=src)
    if len(df) == 0:
        raise InputError("posterior", src, "has a header but no rows; give a CSV written by `publicself infer`")
    for c in ("t", "p_apple", "p_pear", "se"):
        if c not in df.columns:
            continue
        num = _numbers(df[c])
        bad = np.flatnonzero(num.isna().to_numpy() & df[c].notna().to_numpy())
        if len(bad):
            raise InputError(f"{c}[{bad[0]}]", df[c].iloc[bad[0]], "not a number; every value in this column must be "
                             "numeric", source=src)
        df[c] = num.astype(float)
    checks = (("t", np.isfinite(df["t"]), "a finite step number"),
              ("p_apple", df["p_apple"].between(0, 1), "a probability in [0, 1]"),
              ("p_pear", df["p_pear"].between(0, 1), "a probability in [0, 1]"))
    for c, ok, want in checks:
        bad = np.flatnonzero(~ok.to_numpy())
        if len(bad):
            raise InputError(f"{c}[{bad[0]}]", float(df[c].iloc[bad[0]]), f"expected {want}", source=src)
    return df
