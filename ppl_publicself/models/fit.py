"""Fitting a model's continuous settings to recorded episodes by gradient through the
enumerated whole-episode program (:mod:`ppl_publicself.models.program`).

The objective is the exact log likelihood of the actions the subject saw, ``log p(actions |
settings)``, summed over episodes: Pyro's ``TraceEnum_ELBO`` with an empty guide sums out the
intention and every fruit's state, so it is exact where the state space fits in memory (the
small worlds; the full world does not fit). A MAP fit adds log priors. Standard errors come from
the observed information (the Hessian of the objective at the optimum, by autograd); a profile
over a grid (:func:`profile`) is the grid search this replaces, and a check of it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import torch
from torch.distributions import constraints, transform_to

from ..errors import InputError
from .program import program

__all__ = ["fit", "profile", "FitResult", "log_likelihood", "work_estimate"]

#: the settings :func:`fit` can learn, each a scalar (``prior`` is fitted as P(apple))
FITTABLE = ("rationality", "p_detect", "q_away", "p_apple")
_CONSTRAINT = {"rationality": constraints.positive, "p_detect": constraints.unit_interval,
               "q_away": constraints.unit_interval, "p_apple": constraints.unit_interval}


@dataclass
class FitResult:
    """What :func:`fit` found: ``estimate`` and ``se`` (NaN where the observed information is not
    positive definite, e.g. at a bound) per setting, the log likelihood there, and how it got there."""

    estimate: dict[str, float]
    se: dict[str, float]
    log_likelihood: float
    n_episodes: int
    n_actions: int
    iterations: int
    seconds: float
    converged: bool
    method: str = "ML"
    trace: list[float] = field(default_factory=list)

    def __repr__(self) -> str:
        parts = ", ".join(f"{k} = {v:.4g} (s.e. {self.se[k]:.2g})" for k, v in self.estimate.items())
        return (f"FitResult({self.method}: {parts}; log likelihood {self.log_likelihood:.4f} over "
                f"{self.n_actions} actions in {self.n_episodes} episodes, {self.iterations} iterations, "
                f"{self.seconds:.1f} s)")


def _check(spec, episodes, learn) -> tuple[list, tuple[str, ...]]:
    from ..world import Episode

    eps = [episodes] if isinstance(episodes, Episode) else list(episodes)
    if not eps or not all(isinstance(e, Episode) for e in eps):
        raise InputError("episodes", episodes, "an Episode or a non-empty sequence of them")
    learn = (learn,) if isinstance(learn, str) else tuple(learn)
    if not learn:
        raise InputError("learn", learn, f"name at least one of {', '.join(FITTABLE)}")
    for k in learn:
        if k not in FITTABLE:
            raise InputError("learn", k, f"settings that can be fitted: {', '.join(FITTABLE)}")
    if len(set(learn)) != len(learn):
        raise InputError("learn", learn, "name each setting once")
    if spec.belief == "deterministic" and ({"p_detect", "q_away"} & set(learn)):
        raise InputError("learn", learn, "p_detect and q_away act only in probabilistic mode; use "
                         "models.make(..., belief='probabilistic')")
    return eps, learn


def _program_kwargs(values: dict[str, torch.Tensor]) -> dict:
    kw = {k: v for k, v in values.items() if k != "p_apple"}
    if "p_apple" in values:
        kw["prior"] = torch.stack([values["p_apple"], 1.0 - values["p_apple"]])
    return kw


def _log_likelihood_fn(spec, eps):
    """The program of ``eps`` (each episode conditioned once) and a function of the settings'
    values (numbers or tensors) giving its exact log likelihood, for repeated evaluation."""
    from pyro.infer import TraceEnum_ELBO

    prog = program(spec, eps)
    elbo = TraceEnum_ELBO(max_plate_nesting=0)

    def ll(values: dict, grad: bool = True) -> torch.Tensor:
        vals = {k: torch.as_tensor(v, dtype=torch.float64) for k, v in values.items()}
        for v in vals.values():
            if grad and not v.requires_grad:
                v.requires_grad_(True)  # the program reads a tensor setting as it is
        prog.settings = _program_kwargs(vals)
        if not grad:  # a value alone (a profile): at a bound the likelihood may not depend on the setting at all
            return torch.tensor(-elbo.loss(prog, lambda: None), dtype=torch.float64)
        return -elbo.differentiable_loss(prog, lambda: None)

    return prog, ll


def log_likelihood(spec, episodes, **values) -> torch.Tensor:
    """``log p(actions | settings)`` summed over ``episodes``, exact (a differentiable scalar
    tensor): the values given (numbers or tensors; ``p_apple`` for the prior) replace the spec's."""
    eps, _ = _check(spec, episodes, tuple(values) or ("rationality",))
    return _log_likelihood_fn(spec, eps)[1](values)


def work_estimate(prog) -> int:
    """Elements one evaluation of the likelihood of ``prog`` enumerates: per episode, the largest
    tensor (:attr:`~ppl_publicself.models.program.EpisodeProgram.enumeration_size`) times its steps.
    On one CPU core an evaluation takes about 2 s plus 1e-8 s per element."""
    return int(sum(n * len(m.evidence.action_observed) for (n, _), m in zip(prog._enumeration_sizes(), prog.models)))


def _budget(prog, total: int, desc: str, unit: str, progress: bool):
    """Refuse, before any work, a program whose enumeration exceeds its bound (the estimate named);
    state the budget (``total`` evaluations of the work estimate, on stdout) and return the progress
    bar (on stderr where it is a terminal)."""
    from tqdm.auto import tqdm

    prog.check_size()
    if progress:
        n = max(s for s, _ in prog._enumeration_sizes())
        limit = "no limit" if prog.max_elements is None else f"limit {prog.max_elements:.3g}"
        print(f"{desc}: budget at most {total} {unit}s of the exact likelihood, each enumerating about "
              f"{work_estimate(prog):.3g} elements (largest tensor {n:.3g} elements, {limit})", flush=True)
    return tqdm(total=total, desc=desc, unit=unit, disable=None if progress else True, leave=False)


def _initial(spec, name: str, init: dict | None) -> float:
    if init and name in init:
        return float(init[name])
    s = spec.settings
    v = {"rationality": s.rationality, "p_detect": s.p_detect, "q_away": s.q_away,
         "p_apple": s.prior[0] / sum(s.prior)}[name]
    if name != "rationality":
        v = min(max(v, 0.02), 0.98)  # start inside the interval
    return v


def fit(spec, episodes, learn: str | Sequence[str] = ("rationality",), *, init: dict | None = None,
        priors: dict | None = None, max_iter: int = 100, tol: float = 1e-7, progress: bool = False) -> FitResult:
    """Maximum-likelihood (or, with ``priors``, MAP) estimates of the settings named in ``learn``
    (of :data:`FITTABLE`) of ``spec``, from the actions in ``episodes``, by L-BFGS on the exact log
    likelihood (gradients through the enumerated program), in each setting's unconstrained space.

    ``init``: starting values (default: the spec's). ``priors``: a torch distribution per setting
    whose log density is added (a MAP fit). Standard errors are from the observed information in
    the settings' own scale."""
    import pyro

    eps, learn = _check(spec, episodes, learn)
    priors = dict(priors or {})
    for k in priors:
        if k not in learn:
            raise InputError("priors", k, "give priors only for the settings being fitted")
    t0 = time.perf_counter()
    xs = {k: transform_to(_CONSTRAINT[k]).inv(torch.tensor(_initial(spec, k, init), dtype=torch.float64))
          .detach().clone().requires_grad_(True) for k in learn}
    opt = torch.optim.LBFGS(list(xs.values()), lr=1.0, max_iter=max_iter, tolerance_grad=tol,
                            tolerance_change=1e-10, line_search_fn="strong_wolfe")
    history: list[float] = []

    prog, log_lik = _log_likelihood_fn(spec, eps)
    max_eval = max_iter * 5 // 4  # torch's L-BFGS default bound on evaluations
    bar = _budget(prog, max_eval, "fit", "evaluation", progress)

    def objective(values):
        ll = log_lik(values)
        for k, d in priors.items():
            ll = ll + d.log_prob(values[k]).sum()
        return ll

    def closure():
        opt.zero_grad()
        values = {k: transform_to(_CONSTRAINT[k])(x) for k, x in xs.items()}
        loss = -objective(values)
        loss.backward()
        history.append(-loss.item())
        bar.update(1)
        bar.set_postfix_str(f"log likelihood {history[-1]:.6f}", refresh=False)
        return loss

    with pyro.validation_enabled(False):
        try:
            opt.step(closure)
        except ValueError as e:  # Pyro: the ELBO has no gradient (no learned setting enters it)
            if "cannot be differentiated" not in str(e):
                raise
            raise InputError("learn", list(learn), f"the likelihood of these episodes does not depend on "
                             f"{', '.join(learn)} under the {spec.perspective} perspective with {spec.belief} beliefs, "
                             "so there is nothing to fit; learn another setting or use other episodes") from None
        est = {k: float(transform_to(_CONSTRAINT[k])(x.detach())) for k, x in xs.items()}
        grad_norm = max(abs(float(x.grad)) for x in xs.values()) if all(x.grad is not None for x in xs.values()) else math.inf
        theta = torch.tensor([est[k] for k in learn], dtype=torch.float64)

        def f(th):
            return -objective({k: th[i] for i, k in enumerate(learn)})

        bar.set_description_str("fit: standard errors (Hessian)")
        hess = torch.autograd.functional.hessian(f, theta)
        ll = -float(f(theta).detach())
        bar.close()
    se = {k: math.nan for k in learn}
    try:
        cov = torch.linalg.inv(hess)
        if bool((torch.linalg.eigvalsh(hess) > 0).all()):
            se = {k: math.sqrt(float(cov[i, i])) for i, k in enumerate(learn)}
    except RuntimeError:
        pass
    n_actions = int(sum(m.evidence.action_observed.sum() for m in prog.models))
    return FitResult(est, se, ll, len(eps), n_actions, len(history), time.perf_counter() - t0,
                     converged=grad_norm < 1e-4, method="MAP" if priors else "ML", trace=history)


def profile(spec, episodes, name: str, values: Sequence[float], *, progress: bool = False, workers: int | None = None,
            scheduler: str | None = None, client=None) -> np.ndarray:
    """The exact log likelihood at each of ``values`` of the setting ``name`` (others at the
    spec's): the grid search that :func:`fit` replaces, and a check of it. ``workers`` (a local
    Dask cluster), ``scheduler`` (an existing one) or ``client`` evaluate the values in chunks on
    several processes (:mod:`ppl_publicself.parallel`): the same numbers, bit for bit."""
    from ..parallel import client_for, map_tasks

    eps, _ = _check(spec, episodes, (name,))
    values = [float(v) for v in values]
    with client_for(workers, scheduler, client, quiet=not progress) as client:
        if client is None:
            return _profile_chunk(spec, eps, name, values, progress)
        n = max(1, len(client.scheduler_info(n_workers=-1).get("workers", {})))
        size = max(1, -(-len(values) // n))
        chunks = [values[i:i + size] for i in range(0, len(values), size)]
        parts = map_tasks(_profile_chunk, [(spec, eps, name, c, False) for c in chunks], star=True, client=client,
                          desc=f"profile {name}", progress=progress)
    return np.concatenate(parts) if parts else np.array([])


def _profile_chunk(spec, eps, name: str, values: list, progress: bool) -> np.ndarray:
    """The exact log likelihood at each of ``values`` (one task of :func:`profile`)."""
    import pyro

    prog, log_lik = _log_likelihood_fn(spec, eps)
    bar = _budget(prog, len(values), f"profile {name}", "point", progress)
    out = []
    with pyro.validation_enabled(False):
        for v in values:
            out.append(log_lik({name: float(v)}, grad=False).item())
            bar.update(1)
    bar.close()
    return np.array(out)
