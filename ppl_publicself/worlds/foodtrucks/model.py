"""Theory of mind in the food-truck world: BToM, PublicSelf and the original's alternatives.

The generative story (Baker et al. 2017, written as one Pyro program, :meth:`FoodTruckModel.program`):

* ``desire`` ~ uniform over the utility grid (one utility per truck K, L, M);
* ``belief_0`` ~ uniform over the student's initial beliefs about the far spot (the corners of the
  belief grid, pulled towards the centre by ``shrink`` as in the original);
* at the start and after every move the student looks: ``sight_t`` ~ P(o | cell, true world)
  and updates its belief by Bayes' rule (``belief_t``, a deterministic function of the past);
* ``action_t`` ~ Boltzmann(``beta`` x Q(belief_t, cell_t, desire)), from
  :mod:`ppl_publicself.worlds.foodtrucks.planning`;
* the observer sees ``position_{t+1}`` ~ P(c' | cell_t, action_t, true world).

Sights and actions are latent (the observer sees only positions), so the model marginalises over
every sight and action consistent with the path; beliefs that coincide to ``2**-16`` are merged,
as in the original. Each step is a small hidden Markov model over the student's reachable
beliefs, tabulated by :meth:`FoodTruckModel.tables`. A conditioned :class:`FoodTruckModel` is a
model the package's shared engines run (it implements
:class:`~ppl_publicself.inference.interface.SequentialModel`: ``init``, ``substeps``,
``summaries``); :func:`ppl_publicself.worlds.foodtrucks.infer.infer_scenario` runs
:class:`~ppl_publicself.inference.Enumeration` on it, and Pyro's enumeration of
:meth:`~FoodTruckModel.program` (the same story as one whole-path model) gives the same answer.

Variants (``FOODTRUCK_MODELS``), one argument of :func:`make_foodtrucks`:

* ``btom``: the observer's inference, knowing the true world;
* ``truebelief``: the student knows the true world (its initial belief is that world);
* ``nocost``: moves are free and the future is not discounted (the original's alternative);
* ``publicself``: the *student's* inference of what this observer attributes to it. The student
  does not know the far spot unless it has seen it, so it mixes the observer's inference under
  each possible world by its own final belief (estimated by BToM's posterior mean).
"""

from __future__ import annotations

import copy
import functools
from dataclasses import dataclass, field, replace

import numpy as np

from ...errors import InputError
from .planning import PlannerSettings, Solution, solve
from .isovist import observation_table

__all__ = ["FOODTRUCK_MODELS", "FoodTruckSpec", "FoodTruckModel", "FoodTruckPosterior", "make_foodtrucks",
           "PRECISION"]

FOODTRUCK_MODELS = ("btom", "truebelief", "nocost", "publicself")
#: beliefs equal to this precision are one belief (the original's ``b_precision``)
PRECISION = 2.0 ** 16


@dataclass(frozen=True)
class FoodTruckSpec:
    """A food-truck model before it sees a scenario."""

    model: str = "btom"
    beta: float = 2.5
    shrink: float = 0.075
    planner: PlannerSettings = field(default_factory=PlannerSettings)

    def __post_init__(self):
        if self.model not in FOODTRUCK_MODELS:
            raise InputError("model", self.model, f"use one of {', '.join(FOODTRUCK_MODELS)}")
        b = self.beta
        if isinstance(b, bool) or not isinstance(b, (int, float, np.floating)) or not (np.isfinite(b) and 0 <= b <= 1000):
            raise InputError("beta", b, "use a finite rationality from 0 to 1000")
        if not (isinstance(self.shrink, (int, float)) and 0 <= self.shrink < 1):
            raise InputError("shrink", self.shrink, "use a number in [0, 1)")

    def replace(self, **changes) -> "FoodTruckSpec":
        return replace(self, **changes)

    def planner_settings(self) -> PlannerSettings:
        if self.model == "nocost":
            return replace(self.planner, move_cost=0.0, discount=1.0)
        return self.planner

    def condition(self, scenario, world: int | None = None) -> "FoodTruckModel":
        """The model conditioned on ``scenario`` (the observer's true world, or ``world``)."""
        return FoodTruckModel(self, scenario, scenario.world if world is None else world)


def make_foodtrucks(model: str = "btom", beta: float = 2.5, **kw) -> FoodTruckSpec:
    """A food-truck theory-of-mind model by name (see :data:`FOODTRUCK_MODELS`)."""
    return FoodTruckSpec(model, beta, **kw)


@dataclass
class FoodTruckPosterior:
    """What a model infers along one scenario's path, one row per step ``t`` (the student at
    ``path[t]``): ``desire[t]`` the expected desire rating (1 to 7) of K, L, M given steps
    ``0..t``; ``belief[t]`` the expected initial belief over the far spot (L, M, nothing) given
    steps ``0..t``; ``p_desire[t]`` the full posterior over the utility grid; ``log_evidence[t]``
    the log probability of the path up to ``t``; ``own_belief[t]`` the student's own belief at
    ``t`` (its posterior mean)."""

    model: str
    beta: float
    scenario: int
    desire: np.ndarray
    belief: np.ndarray
    p_desire: np.ndarray
    log_evidence: np.ndarray
    own_belief: np.ndarray | None = None

    @property
    def final(self) -> dict[str, np.ndarray]:
        """The last step's desire and belief (what the original compares with people)."""
        return {"desire": self.desire[-1], "belief": self.belief[-1]}


def _log(x: np.ndarray) -> np.ndarray:
    """log, with log 0 = -inf and no warning."""
    return np.log(x, out=np.full(x.shape, -np.inf), where=x > 0)


def _unique_rows(b: np.ndarray):
    key = np.round(b * PRECISION) / PRECISION
    uniq, inv = np.unique(key, axis=0, return_inverse=True)
    return uniq / uniq.sum(1, keepdims=True), inv.ravel()


class FoodTruckModel:
    """A :class:`FoodTruckSpec` conditioned on one scenario's path, in the true world ``world``.

    ``beliefs[t]`` holds the student's reachable beliefs at step ``t`` (after its sight at the
    cell ``path[t]``), and :meth:`tables` the probability of each at ``t = 0`` and the transition
    ``M_t[g, z, z']`` from step ``t`` to ``t + 1`` (sight, action and the observed move
    marginalised).
    """

    def __init__(self, spec: FoodTruckSpec, scenario, world: int):
        if spec.model == "publicself":
            raise InputError("model", "publicself", "PublicSelf mixes BToM over worlds; use "
                             "worlds.foodtrucks.infer_scenario(spec, scenario)")
        self.spec, self.scenario, self.world = spec, scenario, world
        self.beta, self._torch = float(spec.beta), None
        campus = scenario.campus
        self.solution: Solution = solve(campus, spec.planner_settings())
        self.T = campus.transitions()
        self.O = observation_table(campus)
        self._build()

    # ------------------------------------------------------------------ tables
    def _initial(self) -> np.ndarray:
        W = self.scenario.campus.n_worlds
        if self.spec.model == "truebelief":
            return np.eye(W)[[self.world]]
        pts = self.solution.grid.points
        return pts * (1 - self.spec.shrink) + self.spec.shrink / W

    def _build(self):
        import scipy.sparse as sp

        path, w0 = self.scenario.path, self.world
        T, O = self.T, self.O
        b0 = self._initial()
        c0 = path[0]
        # the first sight: joint[z, w, o]
        joint = b0[:, :, None] * O[None, :, c0, :]
        mass = joint.sum(1)
        zs, os_ = np.nonzero(mass > 0)
        post = joint[zs, :, os_] / mass[zs, os_, None]
        uniq, inv = _unique_rows(post)
        init = np.zeros(len(uniq))
        np.add.at(init, inv, O[w0, c0, os_] / len(b0))
        first = np.zeros((len(b0), O.shape[2]), np.int64)  # (prior belief, sight) -> belief after the first sight
        first_ok = np.zeros(first.shape)
        first[zs, os_], first_ok[zs, os_] = inv, 1.0
        self._first = (first, first_ok, len(b0))
        self.beliefs = [uniq]
        self._init = init
        self.steps = []  # per t: dict with src, dst, action, sight, weight (true-world likelihood)
        for t in range(len(path) - 1):
            c, c2 = path[t], path[t + 1]
            B = self.beliefs[-1]
            # joint[z, a, w, o] = b_z(w) P(c2 | c, a, w) P(o | c2, w)
            joint = B[:, None, :, None] * T[None, :, :, c, c2].transpose(0, 2, 1)[:, :, :, None] * O[None, None, :, c2, :]
            mass = joint.sum(2)  # (Z, A, O)
            z, a, o = np.nonzero(mass > 0)
            post = joint[z, a, :, o] / mass[z, a, o, None]
            like = T[w0, a, c, c2] * O[w0, c2, o]
            keep = like > 0
            if not np.any(keep):
                raise InputError("scenario.path", self.scenario.number, f"step {t} ({c} -> {c2}) cannot happen in "
                                 f"world {w0} of this map")
            z, a, o, post, like = z[keep], a[keep], o[keep], post[keep], like[keep]
            uniq, inv = _unique_rows(post)
            self.beliefs.append(uniq)
            flat = z * len(uniq) + inv  # which (belief, next belief) pair each (z, a, o) feeds
            scatter = sp.csr_matrix((np.ones(len(flat)), (flat, np.arange(len(flat)))),
                                    shape=(len(B) * len(uniq), len(flat)))
            self.steps.append({"src": z, "dst": inv, "action": a, "sight": o, "like": like, "scatter": scatter})
        # beta-free Q at each step's beliefs and cell: q[t][g, z, a]
        sol = self.solution
        self.q = [sol.q_at(B, path[t]) for t, B in enumerate(self.beliefs[:-1])]

    def log_policy(self, t: int, beta: float | None = None) -> np.ndarray:
        """``log pi[g, z, a]`` at step ``t``: the Boltzmann policy at each reachable belief."""
        beta = self.spec.beta if beta is None else beta
        x = beta * self.q[t]
        x = x - x.max(-1, keepdims=True)
        return x - np.log(np.exp(x).sum(-1, keepdims=True))

    def tables(self, beta: float | None = None) -> dict:
        """The HMM, in probabilities: ``prior_desire (G,)``, ``init (Z0,)`` and per step ``M[t]``
        ``(G, Z_t, Z_t+1)`` = sum over (sight, action) of P(action | belief, desire) x
        P(observed move, sight | action, true world), restricted to the updates the student's own
        model allows."""
        G = len(self.solution.desires)
        Ms = []
        for t, st in enumerate(self.steps):
            pol = np.exp(self.log_policy(t, beta))  # (G, Z, A)
            w = pol[:, st["src"], st["action"]] * st["like"]  # (G, K)
            Ms.append((st["scatter"] @ w.T).T.reshape(G, len(self.beliefs[t]), len(self.beliefs[t + 1])))
        return {"prior_desire": np.full(G, 1.0 / G), "init": self._init.copy(), "M": Ms}

    # ------------------------------------------------------------------ the engines' protocol
    #: see :class:`ppl_publicself.inference.interface.SequentialModel`
    hypothesis_site = "desire"
    state_event_dims = {"z": 0, "z0": 0}

    @property
    def name(self) -> str:
        return f"foodtrucks/{self.spec.model}"

    @property
    def n_steps(self) -> int:
        return len(self.scenario.path)

    @property
    def n_hypotheses(self) -> int:
        return len(self.solution.desires)

    @functools.cached_property
    def hypothesis_group(self):
        """The posterior's answer is the desire itself (built once: the engines read it every step)."""
        import torch

        return torch.arange(self.n_hypotheses)

    @property
    def state_radix(self) -> int:
        return max(len(b) for b in self.beliefs) + 1

    def at(self, beta: float) -> "FoodTruckModel":
        """This model (its tables shared) at rationality ``beta``."""
        out = copy.copy(self)
        out.beta, out._torch = float(beta), None
        return out

    def _tensors(self) -> dict:
        import torch

        if self._torch is None:
            n_obs = self.O.shape[2]
            upd = []
            for t, st in enumerate(self.steps):
                U = np.zeros((len(self.beliefs[t]), self.T.shape[1], n_obs), np.int64)
                ok = np.zeros(U.shape)
                U[st["src"], st["action"], st["sight"]] = st["dst"]
                ok[st["src"], st["action"], st["sight"]] = 1.0
                upd.append((torch.as_tensor(U), torch.as_tensor(_log(ok))))
            first, first_ok, n_prior = self._first
            self._torch = {
                "T": torch.as_tensor(self.T[self.world]), "O": torch.as_tensor(self.O[self.world]),
                "pol": [torch.as_tensor(self.log_policy(t, self.beta)) for t in range(len(self.steps))],
                "upd": upd, "first": torch.as_tensor(first), "first_log_ok": torch.as_tensor(_log(first_ok)),
                "n_prior": n_prior, "beliefs": [torch.as_tensor(b) for b in self.beliefs]}
        return self._torch

    def init(self, state: dict, num_particles: int) -> None:
        """``desire`` ~ uniform over the utility grid (the enumerated hypothesis)."""
        import pyro
        import pyro.distributions as dist
        import torch

        G = self.n_hypotheses
        state["desire"] = pyro.sample("desire", dist.Categorical(torch.full((G,), 1.0 / G, dtype=torch.float64)),
                                      infer={"enumerate": "parallel"})
        state["z"] = torch.zeros(num_particles, dtype=torch.long)
        state["z0"] = torch.zeros(num_particles, dtype=torch.long)

    def substeps(self, t: int) -> list:
        """Step 0: the student's prior belief and first sight; step ``t > 0``: the move from
        ``path[t - 1]`` to ``path[t]`` (action, observed position, sight, belief update)."""
        from ...models.steps import Substep

        if t == 0:
            return [Substep("sight_0", self._look, branching=self._first[2] * self.O.shape[2])]
        return [Substep(f"move_{t}", lambda state: self._move(state, t - 1),
                        branching=self.T.shape[1] * self.O.shape[2])]

    def _look(self, state: dict) -> None:
        """``belief_prior`` ~ uniform over the initial beliefs, ``sight_0`` ~ P(o | path[0], world);
        the student's belief after it (kept twice: ``z`` now, ``z0`` the initial belief)."""
        import pyro
        import pyro.distributions as dist
        import torch

        tab = self._tensors()
        z = state["z"]
        n = tab["n_prior"]
        with pyro.plate("particles", z.shape[-1], dim=-1):
            b = pyro.sample("belief_prior", dist.Categorical(torch.full((n,), 1.0 / n, dtype=torch.float64)))
            o = pyro.sample("sight_0", dist.Categorical(tab["O"][self.scenario.path[0]]))
            pyro.factor("consistent_0", tab["first_log_ok"][b, o])
        state["z"] = state["z0"] = tab["first"][b, o] + 0 * z

    def _move(self, state: dict, t: int) -> None:
        """``action_t`` ~ Boltzmann(beta Q(belief, cell, desire)), ``position_{t+1}`` observed,
        ``sight_{t+1}`` ~ P(o | cell, world), and the student's Bayesian update (a factor keeps
        the updates its own model allows)."""
        import pyro
        import pyro.distributions as dist
        import torch

        tab = self._tensors()
        path = self.scenario.path
        z, g = state["z"], state["desire"]
        U, log_ok = tab["upd"][t]
        with pyro.plate("particles", z.shape[-1], dim=-1):
            a = pyro.sample(f"action_{t}", dist.Categorical(logits=tab["pol"][t][g, z]))
            pyro.sample(f"position_{t + 1}", dist.Categorical(tab["T"][a, path[t]]), obs=torch.tensor(path[t + 1]))
            o = pyro.sample(f"sight_{t + 1}", dist.Categorical(tab["O"][path[t + 1]]))
            pyro.factor(f"consistent_{t + 1}", log_ok[z, a, o])
        state["z"] = U[z, a, o]

    def summaries(self, state: dict, t: int) -> dict:
        """``belief``: the student's initial belief (after its first sight) over the far spot;
        ``own_belief``: its belief now (N, W each)."""
        tab = self._tensors()
        return {"belief": tab["beliefs"][0][state["z0"]], "own_belief": tab["beliefs"][t][state["z"]]}

    def observation(self, t: int) -> tuple[str, int]:
        return f"scenario.path[{t}]", int(self.scenario.path[t])

    def posterior(self, engine, rec: dict, draws: dict) -> "FoodTruckPosterior":
        """The engines' records as a :class:`FoodTruckPosterior`."""
        import torch

        p = torch.stack(rec["p_hypothesis"]).numpy()
        mean = {k: torch.stack([m[k] for m in rec["means"]]).numpy() for k in ("belief", "own_belief")}
        return FoodTruckPosterior(self.spec.model, self.beta, self.scenario.number, p @ self.solution.ranks.astype(float),
                                  mean["belief"], p, np.array(rec["log_evidence"]), mean["own_belief"])

    # ------------------------------------------------------------------ program
    def program(self, beta: float | None = None):
        """The generative story as a Pyro model (for ``poutine.trace``, ``TraceEnum_ELBO``,
        ``infer_discrete``): sites ``desire``, ``belief_0``, then per step ``action_t``,
        ``position_{t+1}`` (observed), ``sight_{t+1}`` and ``belief_{t+1}`` (the student's
        update, a deterministic choice of the next reachable belief)."""
        import pyro
        import pyro.distributions as dist
        import torch

        beta = self.spec.beta if beta is None else beta
        G = len(self.solution.desires)
        T = torch.as_tensor(self.T[self.world])  # (A, C, C)
        O = torch.as_tensor(self.O[self.world])  # (C, O)
        path = self.scenario.path
        n_obs = self.O.shape[2]
        pol = [torch.as_tensor(np.exp(self.log_policy(t, beta))) for t in range(len(self.steps))]
        # update[t][z, a, o] -> index of the next belief (and whether the student's model allows it)
        upd = []
        for t, st in enumerate(self.steps):
            U = np.zeros((len(self.beliefs[t]), pol[t].shape[-1], n_obs), np.int64)
            ok = np.zeros(U.shape)
            U[st["src"], st["action"], st["sight"]] = st["dst"]
            ok[st["src"], st["action"], st["sight"]] = 1.0
            upd.append((torch.as_tensor(U), torch.as_tensor(ok)))
        init = torch.as_tensor(self._init / self._init.sum())
        log_z0 = float(np.log(self._init.sum()))

        def model():
            g = pyro.sample("desire", dist.Categorical(torch.full((G,), 1.0 / G, dtype=torch.float64)),
                            infer={"enumerate": "parallel"})
            z = pyro.sample("belief_0", dist.Categorical(init), infer={"enumerate": "parallel"})
            pyro.factor("sight_0", torch.tensor(log_z0, dtype=torch.float64))
            for t in pyro.markov(range(len(path) - 1)):
                a = pyro.sample(f"action_{t}", dist.Categorical(pol[t][g, z]), infer={"enumerate": "parallel"})
                pyro.sample(f"position_{t + 1}", dist.Categorical(T[a, path[t]]),
                            obs=torch.tensor(path[t + 1]))
                o = pyro.sample(f"sight_{t + 1}", dist.Categorical(O[path[t + 1]]), infer={"enumerate": "parallel"})
                U, ok = upd[t]
                nxt = torch.nn.functional.one_hot(U[z, a, o], len(self.beliefs[t + 1])).to(torch.float64)
                pyro.factor(f"consistent_{t + 1}", torch.log(ok[z, a, o]))
                z = pyro.sample(f"belief_{t + 1}", dist.Categorical(nxt), infer={"enumerate": "parallel"})
            return g

        return model
