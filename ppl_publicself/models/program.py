"""The whole-episode program: one Pyro model of a subject's view of one or more episodes, for
Pyro's own tools (``poutine.trace``, ``Predictive``, ``infer_discrete``, ``TraceEnum_ELBO``).

It is the story of :mod:`ppl_publicself.models.tom` with the steps in sequence: the same tables
(:meth:`TheoryOfMindModel.forward_tables`), the same view factor
(:meth:`~TheoryOfMindModel.view_log_factor`) and the same action likelihood
(:meth:`~TheoryOfMindModel.action_logits`). Only the encoding of the notice sites differs. The
engines draw ``notice_{t,f}`` (0: not noticed, ``k``: noticed now at the ``k``-th cell that can be
noticed at ``t``) and carry the cells themselves. Here each fruit's state is a site
``state_{t}_{f}`` at every step: an index into ``program.support[e][f]``, the cells the fruit
can be in under the subject's prior followed by "not known yet" (the model's bucket ``C``).
Its transition is the notice distribution for a fruit not known, and the identity for one
already known. The states form a Markov chain (``pyro.markov``), so
enumeration needs dimensions for two steps only.

``program(spec, episode)()`` runs it. Each setting (``rationality``, ``p_detect``, ``q_away``,
``prior``) is the spec's number by default. It may instead be ``"param"`` (a ``pyro.param``,
initialised at the spec's value, with its constraint) or a Pyro distribution (a sample site of
that name). Actions are observed (``observe=True``), sampled (``observe=False``), or observed
before step ``k`` and sampled from ``k`` on (``observe=k``): what the subject expects the actor
to do next.
"""

from __future__ import annotations

import math
import operator
from typing import Any, Sequence

import pyro
import pyro.distributions as dist
import torch
from torch.distributions import constraints

from ..errors import InputError
from .tom import STEP_ORDER, TheoryOfMindModel

__all__ = ["program", "EpisodeProgram", "SETTINGS", "MAX_ELEMENTS", "predict_action", "predictive_actions"]

#: the continuous settings a program can read from ``pyro.param`` or sample sites, with their constraints
SETTINGS = {"rationality": constraints.positive, "p_detect": constraints.unit_interval,
            "q_away": constraints.unit_interval, "prior": constraints.simplex}

#: the default bound on :attr:`EpisodeProgram.enumeration_size`, the elements of the largest
#: tensor that enumerating the program builds (2e8 float64 elements: 1.6 GB for that tensor alone)
MAX_ELEMENTS = 2e8


class _ActionCategorical(dist.Categorical):
    """The action's Categorical, normalised in the likelihood's precision (as the engines'
    action site is) with log-probabilities widened to float64 for the enumerated sums."""

    def log_prob(self, value):
        return super().log_prob(value).to(torch.float64)


class EpisodeProgram:
    """A Pyro model (callable with no arguments) of one subject's view of ``episodes``.

    ``max_plate_nesting`` is 0: the program has no plates, and Pyro's enumerating tools put
    the discrete sites in dimensions from -1 on. Sites, for episode prefix ``p`` (empty for one
    episode, ``"e{i}/"`` for several): ``p + "iota"`` (intention, 0 apple, 1 pear), ``p +
    "state_{t}_{f}"`` (fruit ``f``'s attributed state after step ``t``: ``support[e][f][k]`` is
    its cell, the last entry "not known"), factors ``p + "view_{t}"``,
    and ``p + "action_{t}"`` at the steps the subject sees an action; with a rationality grid
    ``p + "rationality_index"`` (static, enumerated), and with ``edge_actions`` the factors
    ``p + "entry_{t}"`` and ``p + "exit_{t}"``. Settings are global sites
    or params named as in :data:`SETTINGS`.

    Enumerating the program (``TraceEnum_ELBO``, ``infer_discrete``, and so
    :func:`predict_action`) holds every joint state of the fruits at once: the largest tensor
    it builds has about :attr:`enumeration_size` elements. Where that exceeds ``max_elements``
    (default :data:`MAX_ELEMENTS`, 2e8; ``None``: no bound), calling the program under
    enumeration raises an :class:`~ppl_publicself.errors.InputError` naming the size before
    anything is allocated. A full-world episode of PublicSelf (four fruits, 175 states each)
    needs about 3e11 elements, terabytes: run the step-wise engines there
    (``inference.infer(episode, spec, inference.SIS(...))`` or ``inference.Enumeration()``,
    which keep only the states the evidence leaves possible). Plain tracing (``poutine.trace``,
    ``Predictive``) draws one value per site and is not bounded."""

    max_plate_nesting = 0

    def __init__(self, models: Sequence[TheoryOfMindModel], *, observe=True, settings: dict | None = None,
                 max_elements: float | None = MAX_ELEMENTS):
        from .._checks import real

        self.models = list(models)
        self.observe = observe
        self.settings = dict(settings or {})
        self.max_elements = None if max_elements is None else real(
            "max_elements", max_elements, "a number >= 1 of tensor elements (default 2e8), or None for no bound",
            lo=1.0)
        self.prefixes = [""] if len(self.models) == 1 else [f"e{i}/" for i in range(len(self.models))]
        self._kernels: list[dict] = [{} for _ in self.models]
        #: per episode and fruit, the cells a state index stands for (the prior's support, then
        #: the bucket "not known"): enumeration runs over these only
        self.support = [[torch.cat([torch.nonzero(m._prior_w[f, :m.bucket] > 0).flatten(),
                                    torch.tensor([m.bucket])]) for f in range(m.evidence.n_fruits)]
                        for m in self.models]

    # ------------------------------------------------------------------ the size guard
    @property
    def enumeration_size(self) -> int:
        """Elements of the largest tensor that enumerating the program builds, estimated from
        the supports (the largest over the episodes, which are contracted apart).

        With ``H`` hypotheses (2 intentions, times the rationality grid's size) and ``S_f``
        entries in :attr:`support` for fruit ``f``, one step's joint state has ``J = H * prod_f
        S_f`` entries. Under ``pyro.markov`` the message over that joint meets the transition of
        one fruit (``S_f x S_f``) in a log-sum-exp whose operands broadcast before the sum, and
        the action site holds 5 log-probabilities per joint state, so the estimate is ``J * max(5,
        max_f S_f)``. Measured on CPU, the process's peak grows by about 8 bytes times 1 to 4
        times this number (a medium-world BToM episode of 128,000 joint states: estimate 1.0e7,
        348 MB)."""
        return max(self._enumeration_sizes())[0]

    def _enumeration_sizes(self) -> list[tuple[int, list[int]]]:
        """Per episode, the estimate of :attr:`enumeration_size` and the support sizes."""
        out = []
        for m, sup in zip(self.models, self.support):
            hyp = 2 * (1 if m.grid is None else len(m.settings.rationality_grid))
            sizes = [len(s) for s in sup]
            out.append((hyp * math.prod(sizes) * max([5, *sizes]), sizes))
        return out

    def check_size(self) -> None:
        """Raise the :class:`~ppl_publicself.errors.InputError` of the size guard where
        :attr:`enumeration_size` exceeds ``max_elements``."""
        n, sizes = max(self._enumeration_sizes())
        if self.max_elements is None or n <= self.max_elements:
            return
        sizes = " x ".join(map(str, sizes))
        raise InputError(
            "max_elements", self.max_elements,
            f"enumerating this whole-episode program builds a tensor of about {n:.3g} elements "
            f"({n * 8 / 1e9:.3g} GB in float64, and the process needs several times that): the fruits' states "
            f"({sizes}) are enumerated jointly at every step. Use the step-wise engines instead "
            "(inference.infer(episode, spec, inference.SIS(...)) or inference.Enumeration(), which keep only the "
            "states the evidence leaves possible), a smaller world (WorldConfig.small()), or raise the limit: "
            f"models.program(spec, episode, max_elements={float(n):.3g}) (None: no bound)")

    # ------------------------------------------------------------------ settings
    def _value(self, name: str, default):
        how = self.settings.get(name)
        if how is None:
            return default
        if isinstance(how, str):  # "param"
            init = torch.as_tensor(default, dtype=torch.float64)
            return pyro.param(name, init.clone(), constraint=SETTINGS[name])
        if isinstance(how, dist.Distribution):
            return pyro.sample(name, how)
        return how

    def _settings(self) -> dict[str, Any]:
        s = self.models[0].settings
        return {"rationality": self._value("rationality", s.rationality),
                "p_detect": self._value("p_detect", s.p_detect),
                "q_away": self._value("q_away", s.q_away),
                "prior": self._value("prior", self.models[0].intention_probs)}

    # ------------------------------------------------------------------ the program
    def __call__(self):
        if _enumerating():  # before anything is allocated: enumeration holds every joint state at once
            self.check_size()
        vals = self._settings()
        prior = torch.as_tensor(vals["prior"], dtype=torch.float64)
        prior = prior / prior.sum(-1, keepdim=True)
        for i, (m, pre) in enumerate(zip(self.models, self.prefixes)):
            self._episode(i, m, pre, vals, prior)

    def _tables(self, m: TheoryOfMindModel, vals: dict) -> dict:
        s = m.settings
        fixed = not isinstance(vals["p_detect"], torch.Tensor) and not isinstance(vals["q_away"], torch.Tensor)
        if fixed and float(vals["p_detect"]) == s.p_detect and float(vals["q_away"]) == s.q_away:
            return {"logz": m.logz, "pi": m.pi, "wq": m.wq, "cached": True}
        return {**m.forward_tables(vals["p_detect"], vals["q_away"]), "cached": False}

    def kernel(self, m: TheoryOfMindModel, tables: dict, t: int, f: int, support: torch.Tensor) -> torch.Tensor:
        """(S, S) over the indices of ``support`` (cells, then the bucket): row ``k`` is the
        distribution of fruit ``f``'s state after step ``t`` given ``k`` before it: the identity
        for a known fruit; for one not known (the last row), noticed at cell ``c`` with
        ``wq[t, f, c]`` or still not known with ``1 - pi[t, f]``."""
        S = len(support)
        eye = torch.eye(S, dtype=torch.float64)
        row = tables["wq"][t, f][support]
        row = torch.cat([row[:-1], (row[-1] + (1.0 - tables["pi"][t, f])).reshape(1)])
        return torch.cat([eye[:-1], row[None]], 0)

    def _observed(self, t: int) -> bool:
        if self.observe is True or self.observe is False:
            return bool(self.observe)
        return t < self.observe

    def _episode(self, i: int, m: TheoryOfMindModel, pre: str, vals: dict, prior: torch.Tensor) -> None:
        ev = m.evidence
        F, T = ev.n_fruits, ev.n_steps
        tables = self._tables(m, vals)
        cache = self._kernels[i] if tables["cached"] else {}
        iota = pyro.sample(f"{pre}iota", dist.Categorical(probs=m.intention_prior(prior)),
                           infer={"enumerate": "parallel"})
        if m.grid is not None:  # the rationality, static, enumerated; the model's hypothesis is g * 2 + iota
            rp = torch.tensor(m.settings.rationality_prior, dtype=torch.float64)
            rho = pyro.sample(f"{pre}rationality_index", dist.Categorical(probs=rp), infer={"enumerate": "parallel"})
            hyp = iota + 2 * rho
        else:
            hyp = iota
        support = self.support[i]
        idx = [torch.tensor(len(support[f]) - 1) for f in range(F)]  # "not known"
        run = {"view": self._view, "notice": self._states, "entry": self._entry, "act": self._act}
        for t in pyro.markov(range(T)):
            for kind in STEP_ORDER:  # the engines' order of a step's pieces, written once
                run[kind](m, pre, t, vals, tables, cache, support, idx, hyp)

    def _view(self, m, pre, t, vals, tables, cache, support, idx, hyp) -> None:
        """The subject's own view at ``t``, a factor on the fruits' states."""
        if bool(m.view_informative[t]):
            cell = torch.stack(torch.broadcast_tensors(*[support[f][idx[f]] for f in range(len(idx))]), -1)
            pyro.factor(f"{pre}view_{t}", m.view_log_factor(cell, t, tables["logz"]))

    def _states(self, m, pre, t, vals, tables, cache, support, idx, hyp) -> None:
        """Every fruit's state at ``t`` given its state before (the notice distribution, or the
        identity where the subject does not see the actor); ``idx`` is updated in place."""
        witnessed = bool(m.evidence.witnessed[t])
        for f in range(len(idx)):
            key = (t, f) if witnessed else ("eye", f)
            K = cache.get(key)
            if K is None:
                K = cache[key] = (self.kernel(m, tables, t, f, support[f]) if witnessed
                                  else torch.eye(len(support[f]), dtype=torch.float64))
            # a site at every step, even where the state cannot change: under pyro.markov an
            # enumerated state must be re-sampled at each step to keep its dimension
            idx[f] = pyro.sample(f"{pre}state_{t}_{f}", dist.Categorical(probs=K[idx[f]]),
                                 infer={"enumerate": "parallel"})

    def _edge(self, m, pre, t, kind, vals, support, idx, hyp) -> None:
        """The observer's edges: the action it sees one end of, marginalised (where the actions are
        observed; sampled actions are not conditioned on the recorded edges)."""
        shape, cell, h = self._joint(hyp, support, idx)
        total, _ = m.action_terms(cell, h, t, vals["rationality"], kind=kind)
        pyro.factor(f"{pre}{kind}_{t}", total.reshape(shape))

    def _entry(self, m, pre, t, vals, tables, cache, support, idx, hyp) -> None:
        if m.has_entry(t) and self._observed(t - 1):
            self._edge(m, pre, t, "entry", vals, support, idx, hyp)

    def _act(self, m, pre, t, vals, tables, cache, support, idx, hyp) -> None:
        """The action at ``t`` where the subject sees it (observed, or sampled), else the exit."""
        if bool(m.evidence.action_observed[t]):
            # one row per joint state, as the engines lay out their states
            shape, cell, h = self._joint(hyp, support, idx)
            logp = m.action_logits(cell, h, t, vals["rationality"]).reshape(shape + (-1,))
            obs = m.evidence.actions[t] if self._observed(t) else None
            pyro.sample(f"{pre}action_{t}", _ActionCategorical(logits=logp), obs=obs)
        elif m.has_exit(t) and self._observed(t):
            self._edge(m, pre, t, "exit", vals, support, idx, hyp)

    @staticmethod
    def _joint(hyp, support, idx):
        """The enumerated hypothesis and fruit states broadcast together, flattened to rows: the
        batch shape, the cells (rows, F) and the hypotheses (rows,)."""
        joint = torch.broadcast_tensors(hyp, *[support[f][idx[f]] for f in range(len(support))])
        shape = joint[0].shape
        cell = torch.stack([c.reshape(-1) for c in joint[1:]], -1)
        return shape, cell, joint[0].reshape(-1)

    # ------------------------------------------------------------------ reading traces
    def cells(self, trace, t: int, episode: int = 0) -> torch.Tensor:
        """The fruits' cells after step ``t`` in ``trace`` (the model's bucket ``C`` for a fruit
        not known): the state sites decoded through :attr:`support`."""
        pre, sup = self.prefixes[episode], self.support[episode]
        return torch.stack([sup[f][trace.nodes[f"{pre}state_{t}_{f}"]["value"]] for f in range(len(sup))], -1)

    def notice_history(self, trace, episode: int = 0) -> list[tuple[int, int, int]]:
        """``(t, f, cell)`` for every fruit's first step in the trace's states with a known cell:
        when the subject attributes knowledge of it, and where (cells index ``Evidence.cells_xy``)."""
        m = self.models[episode]
        out, seen = [], set()
        for t in range(m.evidence.n_steps):
            cells = self.cells(trace, t, episode)
            for f in range(m.evidence.n_fruits):
                c = int(cells[f])
                if c != m.bucket and f not in seen:
                    seen.add(f)
                    out.append((t, f, c))
        return out


def _enumerating() -> bool:
    """Whether the program runs under Pyro's enumeration (``TraceEnum_ELBO``, ``infer_discrete``)."""
    from pyro.poutine.enum_messenger import EnumMessenger
    from pyro.poutine.runtime import _PYRO_STACK

    return any(isinstance(m, EnumMessenger) for m in _PYRO_STACK)


def program(spec, episodes, *, observe=True, max_elements: float | None = MAX_ELEMENTS, **settings) -> EpisodeProgram:
    """The whole-episode Pyro model of ``spec`` (from :func:`ppl_publicself.models.make`) on one
    episode or a sequence of them (independent, sharing the settings).

    ``observe``: ``True`` (actions observed), ``False`` (sampled), or a step ``k`` (observed
    before ``k``, sampled from ``k`` on). ``settings``: for each of ``rationality``,
    ``p_detect``, ``q_away``, ``prior``, a number (or pair for ``prior``) in place of the
    spec's, ``"param"`` (a ``pyro.param`` initialised at the spec's value), a Pyro
    distribution (a sample site), or a tensor that requires grad (used as it is).

    ``max_elements`` bounds :attr:`EpisodeProgram.enumeration_size` (default 2e8; ``None``: no
    bound): under ``TraceEnum_ELBO`` or ``infer_discrete`` a program whose enumeration would
    build a larger tensor raises an :class:`InputError` naming the size (elements and GB) at its
    first call, instead of exhausting memory. Whole-episode enumeration is for small worlds
    (``WorldConfig.small()``) and the smaller models; on full-world episodes use the step-wise
    engines (``inference.SIS``, ``inference.Enumeration``)."""
    from ..world import Episode

    eps = [episodes] if isinstance(episodes, Episode) else list(episodes)
    if not eps or not all(isinstance(e, Episode) for e in eps):
        raise InputError("episodes", episodes, "an Episode or a non-empty sequence of them")
    for k, v in settings.items():
        if k not in SETTINGS:
            raise InputError(k, v, f"settings a program can take: {', '.join(SETTINGS)}")
        if isinstance(v, str) and v != "param":
            raise InputError(k, v, "a number, 'param' (a pyro.param) or a Pyro distribution (a sample site)")
        if k == "rationality" and spec.settings.rationality_grid is not None:
            raise InputError(k, v, "the model's rationality is the enumerated rationality_grid; drop the grid "
                             "(rationality_grid=None) to fit or set one rationality")
        if isinstance(v, torch.Tensor) and v.requires_grad:
            continue  # a value to differentiate through (models.fit), used as given
        if not isinstance(v, (str, dist.Distribution)):
            spec = spec.replace(**{k: v})  # checked by the spec
            settings = {**settings, k: None}
    if not isinstance(observe, bool):
        try:
            observe = operator.index(observe)
        except TypeError:
            raise InputError("observe", observe, "True, False, or a step k (observe the actions before k)") from None
    models = [spec.condition(e) for e in eps]
    return EpisodeProgram(models, observe=observe, settings={k: v for k, v in settings.items() if v is not None},
                          max_elements=max_elements)


def predict_action(spec, episode, t: int):
    """What the subject expects the actor to do at step ``t`` given the actions it saw before:
    ``P(action_t = k | actions before t)`` for the 5 actions, exact (``TraceEnum_ELBO`` on the
    program of the episode up to ``t``, each action in turn); ``t`` must be a step whose action
    the subject sees. Small worlds (the enumeration holds every fruit's state)."""
    import numpy as np
    from pyro import poutine
    from pyro.infer import TraceEnum_ELBO

    try:
        t = operator.index(t)
    except TypeError:
        raise InputError("t", t, "a step number") from None
    if not 0 <= t < len(episode.actions):
        raise InputError("t", t, f"a step of the episode, 0..{len(episode.actions) - 1}")
    prog = program(spec, episode.prefix(t + 1), observe=t)
    if not bool(prog.models[0].evidence.action_observed[t]):
        raise InputError("t", t, "the subject does not see the action at this step; choose one it sees")
    logs = []
    with pyro.validation_enabled(False):
        for k in range(5):
            cond = poutine.condition(prog, {f"action_{t}": torch.tensor(k)})
            logs.append(-TraceEnum_ELBO(max_plate_nesting=0).loss(cond, lambda: None))
    logs = np.array(logs)
    return np.exp(logs - np.logaddexp.reduce(logs))


def predictive_actions(spec, episode, num_samples: int = 200, seed: int = 0):
    """Posterior-predictive actions at every step: what the subject expects the actor to do at
    ``t`` given what it saw before ``t`` (:func:`predict_action`), for each step whose action it
    sees. Returns ``(probs, draws)``: ``probs`` (T, 5), NaN rows at steps it does not see, and
    ``draws`` (num_samples, T) action indices sampled from those rows with a seeded generator
    (-1 at unseen steps), ready for ``Posterior.to_inference_data(predictive=draws)``, which keeps
    the observed steps' columns (its ``posterior_predictive`` matches ``observed_data`` for
    ``az.plot_ppc``). Small worlds: each step enumerates the whole-episode program up to it,
    under the program's size guard (``max_elements``)."""
    import numpy as np

    from .._checks import whole

    n = whole("num_samples", num_samples, "a whole number of draws from 1 to 1,000,000", lo=1, hi=1_000_000)
    seed = whole("seed", seed, "a whole number >= 0", lo=0)
    T = len(episode.actions)
    seen = spec.condition(episode).evidence.action_observed.numpy()
    probs = np.full((T, 5), np.nan)
    draws = np.full((n, T), -1, dtype=np.int64)
    rng = np.random.default_rng(seed)
    for t in range(T):
        if seen[t]:
            probs[t] = predict_action(spec, episode, t)
            draws[:, t] = rng.choice(5, size=n, p=probs[t] / probs[t].sum())
    return probs, draws
