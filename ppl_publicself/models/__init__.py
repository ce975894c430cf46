"""What each mind believes: PrivateSelf, BToM and PublicSelf as one Pyro generative program.

>>> from ppl_publicself import models
>>> spec = models.make("publicself", belief="probabilistic", likelihood="heuristic")
>>> model = spec.condition(episode)            # the program conditioned on what the subject observes

Swapping the perspective, the belief mode or the likelihood is one argument of :func:`make`.
Models never import inference; engines in :mod:`ppl_publicself.inference` run them.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from ..errors import InputError
from ..policies.likelihood import MetaLikelihood, get_likelihood
from ..world.config import WorldConfig
from .evidence import (PERSPECTIVES, Evidence, Perspective, build_evidence, get_perspective, perspective_names,
                       register_perspective)
from .fit import FitResult, fit, log_likelihood, profile
from .nested import AttentionModel, NestedSpec, make_nested
from .program import EpisodeProgram, predict_action, predictive_actions, program
from .settings import BELIEF_MODES, INTENTIONS, ModelSettings, _check_numbers
from .tom import TheoryOfMindModel

__all__ = ["make", "program", "EpisodeProgram", "predict_action", "predictive_actions", "fit", "profile", "log_likelihood", "FitResult", "ModelSpec", "ModelSettings", "TheoryOfMindModel", "Evidence", "build_evidence",
           "PERSPECTIVES", "BELIEF_MODES", "INTENTIONS", "Perspective", "register_perspective", "get_perspective",
           "perspective_names", "make_nested", "NestedSpec", "AttentionModel"]


@dataclass(frozen=True)
class ModelSpec:
    """A model before it sees an episode: settings plus optional world settings to check against."""

    settings: ModelSettings
    config: WorldConfig | None = None

    @property
    def perspective(self) -> str:
        return self.settings.perspective

    @property
    def belief(self) -> str:
        return self.settings.belief

    def condition(self, episode) -> TheoryOfMindModel:
        """The program conditioned on what this perspective observes of ``episode``."""
        lik = self.settings.likelihood
        if isinstance(lik, MetaLikelihood):
            _check_trained_world(lik, episode.config)
        return TheoryOfMindModel(self.settings, build_evidence(episode, self.settings.perspective, self.config))

    def replace(self, **changes) -> "ModelSpec":
        return ModelSpec(replace(self.settings, **changes), self.config)


#: world settings that do not change the actor's behaviour, so pi_meta need not have been trained
#: on them: the observer's area and its assumptions about the actor's view, and the step limit
OBSERVER_SIDE_SETTINGS = ("observer_area", "assumed_fov_deg", "assumed_range", "max_steps")


def _check_trained_world(lik: MetaLikelihood, config) -> None:
    """Refuse a ``pi_meta`` checkpoint for a world whose actor-side settings (dynamics, view,
    field, fruits, rewards) differ from those it was trained on, as its checkpoint records them."""
    trained = lik.net.meta.get("world")
    if not isinstance(trained, dict):
        return  # a checkpoint that records no world (written by hand) is taken on trust
    mine = config.to_dict()
    for k, v in trained.items():
        if k in OBSERVER_SIDE_SETTINGS or k not in mine:
            continue
        if _as_json(mine[k]) != _as_json(v):
            raise InputError(f"world.{k}", mine[k], f"{lik.path.name} was trained with {k} = {v!r} (on a "
                             f"{trained.get('cols')}x{trained.get('rows')} field); use likelihood='heuristic' for "
                             "other world settings, or train pi_meta on them (`publicself train meta`)")


def _as_json(v):
    """Tuples and lists compare equal, as they do once written to JSON."""
    if isinstance(v, (list, tuple)):
        return [_as_json(x) for x in v]
    return v


def make(perspective: str, *, belief: str = "deterministic", likelihood="pi_meta", rationality: float = 1.0,
         prior=(0.5, 0.5), p_detect: float = 0.8, q_away: float = 0.5,
         config: WorldConfig | None = None, rationality_grid=None, rationality_prior=None, epsilon: float = 0.0,
         situation_prior: str | None = None, situation_weight: float = 0.5, edge_actions: bool = False,
         away_rule: str = "side") -> ModelSpec:
    """Build a theory-of-mind model.

    Parameters
    ----------
    perspective : ``"privateself"``, ``"btom"``, ``"publicself"`` or a registered :class:`Perspective`'s name
        Whose inference: the actor introspecting (``iota0``), the observer (``iota1``), or the
        actor inferring what the observer attributes to it (``iota2``).
    belief : ``"deterministic"`` or ``"probabilistic"``
        The paper's rejection update of attributed knowledge, or perception latents with feedback.
    likelihood : ``"pi_meta"``, ``"heuristic"``, a checkpoint path, or a callable
        The action likelihood ``(features, rationality) -> log-probs``.
    rationality : float
        Scales the likelihood's logits: finite, >= 0 (0 makes every action equally likely).
    prior : (float, float)
        Prior over (apple, pear): finite, >= 0, with a positive sum (normalised).
    p_detect, q_away : float in [0, 1]
        Probabilistic mode: chance of noticing a fruit in the cone at a step; chance of having
        noticed a fruit on the side where the actor was out of the observer's sight.
    config : WorldConfig, optional
        If given, episodes from other world settings are refused.
    rationality_grid, rationality_prior : tuple of floats, optional
        The rationality as a static latent, enumerated exactly with the intention: its values
        (Boltzmann inverse temperatures, in place of ``rationality``) and prior (uniform if None).
        Posteriors in ``Posterior.p_rationality``. Default None: a point mass at ``rationality``.
    epsilon : float in [0, 1)
        Chance that an action is not goal-directed (then uniform over the 5 actions), at each step;
        posteriors in ``Posterior.p_goal_directed``. Default 0 (the paper).
    situation_prior, situation_weight : ``None``, ``"nearest_kind"`` or ``"facing_kind"``; float in [0, 1]
        A prior over the intention from the initial situation as the subject sees it at step 0 (the
        paper's two excluded participants). Default None: off.
    edge_actions : bool
        Use the actions at which the actor leaves or comes back into the observer's sight as
        evidence (the actions consistent with the end the observer sees). Default False (dropped).
    away_rule : ``"side"`` or ``"looked"``
        Probabilistic mode: what the actor may have found while unseen; ``"looked"`` makes it depend
        on its heading and time away (imagined poses). Default ``"side"``.
    """
    get_perspective(perspective)  # a built-in, registered or installed perspective, or an InputError
    if belief not in BELIEF_MODES:
        raise InputError("belief", belief, f"use one of {', '.join(BELIEF_MODES)}")
    if config is not None and not isinstance(config, WorldConfig):
        raise InputError("config", config, "a WorldConfig (the world settings episodes must match) or None")
    nums = _check_numbers(rationality, prior, p_detect, q_away)
    settings = ModelSettings(perspective, belief, get_likelihood(likelihood), **nums, name=f"{perspective}/{belief}",
                             rationality_grid=rationality_grid, rationality_prior=rationality_prior, epsilon=epsilon,
                             situation_prior=situation_prior, situation_weight=situation_weight,
                             edge_actions=edge_actions, away_rule=away_rule)
    return ModelSpec(settings, config)
