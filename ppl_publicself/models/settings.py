"""The settings of the theory-of-mind program (:class:`ModelSettings`) and their checks."""

from __future__ import annotations

import math
from dataclasses import dataclass, field


from .._checks import real
from ..errors import InputError
from .evidence import get_perspective

from ..world.config import INTENTIONS

__all__ = ["ModelSettings", "BELIEF_MODES", "INTENTIONS", "SITUATION_PRIORS", "AWAY_RULES"]

BELIEF_MODES = ("deterministic", "probabilistic")


@dataclass(frozen=True)
class ModelSettings:
    """Settings of a theory-of-mind model (everything but the episode), checked when made (also by
    ``dataclasses.replace``): the numbers become plain floats, or an :class:`InputError` is raised."""

    perspective: str
    """``privateself``, ``btom`` or ``publicself``."""
    belief: str = "deterministic"
    """``deterministic`` (the paper's rejection update) or ``probabilistic`` (perception latents)."""
    likelihood: object = None
    """An action likelihood ``(features, rationality) -> log-probs (..., 5)``."""
    rationality: float = 1.0
    """Scales the likelihood's logits (Boltzmann inverse temperature)."""
    prior: tuple[float, float] = (0.5, 0.5)
    """Prior over the intentions (apple, pear)."""
    p_detect: float = 0.8
    """Probabilistic mode: chance the actor notices an unknown fruit that is in its cone at a step."""
    q_away: float = 0.5
    """Probabilistic mode, ``away_rule="side"``: chance the actor noticed an unknown fruit on the
    side where it was out of the observer's sight, judged when it comes back into view."""
    name: str = field(default="", compare=False)
    rationality_grid: tuple[float, ...] | None = None
    """The actor's rationality as a latent (the paper's section 5: people "could have suspected
    the intentionality of the actor's behaviour"): a grid of Boltzmann inverse temperatures, one
    of which holds for the whole episode, enumerated exactly jointly with the intention. ``None``
    (the default): a point mass at ``rationality``."""
    rationality_prior: tuple[float, ...] | None = None
    """Prior over ``rationality_grid`` (normalised; ``None``: uniform)."""
    epsilon: float = 0.0
    """Chance that an action is not goal-directed: it then comes from a policy with no intention
    (uniform over the 5 actions), independently at every step. 0 (the default): every action
    serves the intention, as in the paper."""
    situation_prior: str | None = None
    """A prior over the intention from the initial situation, as the subject sees it at step 0:
    ``"nearest_kind"`` (the kind of the fruit nearest to the actor when it spawns) or
    ``"facing_kind"`` (the nearest fruit in the actor's assumed cone then), among the fruits whose
    cell the subject knows at step 0 and only if it sees the actor then. A model of the paper's
    two excluded participants, who "related the actor's spawn points to the actor's intention"
    (section 5). ``None`` (the default): off."""
    situation_weight: float = 0.5
    """Strength of the situation prior: the prior becomes ``(1 - w) prior + w onehot(kind)``."""
    edge_actions: bool = False
    """The observer's edges as evidence: the action at which the actor leaves the subject's
    sight (the actions that take it out of the area from the pose seen, marginalised) and the one
    at which it comes back (the actions that could have brought it in, each from its own
    predecessor pose, marginalised). ``False`` (the default): those actions are dropped, as in
    the paper."""
    away_rule: str = "side"
    """Probabilistic mode, what the actor may have found while unseen, judged when it comes back:
    ``"side"`` (the default: every unknown fruit on the side it was away on, chance ``q_away``) or
    ``"looked"`` (a fruit at a cell outside the area is noticed with chance ``1 - (1 -
    p_detect) ** n``, ``n`` the imagined unseen poses whose assumed cone covers the cell: see
    :func:`~ppl_publicself.models.evidence.imagined_away_poses`)."""

    def __post_init__(self):
        get_perspective(self.perspective)  # or an InputError naming the known ones
        if self.belief not in BELIEF_MODES:
            raise InputError("belief", self.belief, f"use one of {', '.join(BELIEF_MODES)}")
        for name, value in _check_numbers(self.rationality, self.prior, self.p_detect, self.q_away).items():
            object.__setattr__(self, name, value)
        for name, value in _check_extras(self.rationality, self.rationality_grid, self.rationality_prior,
                                         self.epsilon, self.situation_prior, self.situation_weight,
                                         self.edge_actions, self.away_rule).items():
            object.__setattr__(self, name, value)


SITUATION_PRIORS = ("nearest_kind", "facing_kind")
AWAY_RULES = ("side", "looked")


def _check_extras(rationality, grid, grid_prior, epsilon, situation, weight, edges, away) -> dict:
    """The settings of the intentionality latents, the situation prior and the observer's edges,
    checked (grids as tuples of floats), or an :class:`InputError` naming the field."""
    out = {}
    hint = "None, or a non-empty tuple of finite numbers >= 0 (Boltzmann inverse temperatures), e.g. (0.5, 1, 2, 4)"
    if grid is None:
        out["rationality_grid"] = None
        if grid_prior is not None:
            raise InputError("rationality_prior", grid_prior, "give rationality_grid too (a prior over its values), "
                             "or leave rationality_prior None")
        out["rationality_prior"] = None
    else:
        try:
            g = tuple(real("rationality_grid", x, hint, lo=0.0) for x in grid)
        except (TypeError, InputError):
            raise InputError("rationality_grid", grid, hint) from None
        if not g:
            raise InputError("rationality_grid", grid, hint)
        if rationality != 1.0:
            raise InputError("rationality", rationality, "rationality_grid sets the rationality; leave rationality "
                             "at 1 or drop the grid")
        out["rationality_grid"] = g
        if grid_prior is None:
            out["rationality_prior"] = tuple(1.0 / len(g) for _ in g)
        else:
            ph = f"{len(g)} finite numbers >= 0 with a positive sum, one per rationality_grid value (None: uniform)"
            try:
                pr = tuple(real("rationality_prior", x, ph, lo=0.0) for x in grid_prior)
            except (TypeError, InputError):
                raise InputError("rationality_prior", grid_prior, ph) from None
            if len(pr) != len(g) or not 0 < sum(pr) < math.inf:
                raise InputError("rationality_prior", grid_prior, ph)
            out["rationality_prior"] = tuple(x / sum(pr) for x in pr)
    out["epsilon"] = real("epsilon", epsilon, "a probability in [0, 1) (0: every action is goal-directed)",
                          lo=0.0, hi=1.0)
    if out["epsilon"] >= 1.0:
        raise InputError("epsilon", epsilon, "a probability in [0, 1): at 1 no action says anything of the intention")
    if situation is not None and situation not in SITUATION_PRIORS:
        raise InputError("situation_prior", situation, f"None (off) or one of {', '.join(SITUATION_PRIORS)}")
    out["situation_weight"] = real("situation_weight", weight, "a number in [0, 1] (0: no effect)", lo=0.0, hi=1.0)
    if not isinstance(edges, bool):
        raise InputError("edge_actions", edges, "True or False")
    if away not in AWAY_RULES:
        raise InputError("away_rule", away, f"use one of {', '.join(AWAY_RULES)}")
    return out


def _check_numbers(rationality, prior, p_detect, q_away) -> dict:
    """The numeric settings as plain floats (``prior`` a pair), or an :class:`InputError`."""
    out = {"rationality": real("rationality", rationality, "a finite number >= 0 (0: uniform actions, larger: "
                               "greedier)", lo=0.0)}
    hint = "two finite numbers >= 0 (apple, pear) with a positive sum, e.g. (0.5, 0.5)"
    try:
        pr = tuple(real("prior", x, hint, lo=0.0) for x in prior)
    except (TypeError, InputError):
        raise InputError("prior", prior, hint) from None
    if len(pr) != 2 or not 0 < sum(pr) < math.inf:
        raise InputError("prior", prior, hint)
    out["prior"] = pr
    for name, v in (("p_detect", p_detect), ("q_away", q_away)):
        out[name] = real(name, v, "a probability in [0, 1]", lo=0.0, hi=1.0)
    return out
