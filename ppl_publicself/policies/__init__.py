"""How agents act: the actor's own policies and the action likelihoods the models use.

* :func:`phi` turns beliefs (pose, velocity, known fruits, intention) into feature vectors;
* an *action likelihood* maps a batch of features to log-probabilities of the 5 actions
  (:class:`MetaLikelihood` is the trained ``pi_meta``, :class:`HeuristicLikelihood` a Boltzmann
  heuristic; any callable with the signature ``(features, rationality) -> log_probs`` works);
* an *actor policy* drives rollouts: any object with ``reset(seed)`` and
  ``act(observation, info) -> int``; :func:`load_actor` builds the shipped ones by name
  (``pi_a`` and ``pi_p`` on first-person images, ``pi_meta``, ``heuristic``, ``random``), and a
  stable-baselines3 ``.zip`` trained on the environment as an :class:`SB3Actor`
  (:func:`load_sb3_model`; :func:`import_sb3_policy` converts a PPO ``MlpPolicy`` to a checkpoint).
"""

from .actors import BeliefActor, ImageActor, default_target, load_actor
from .base import ActorPolicy, RandomPolicy, actor_policy_names, get_actor_policy, register_actor_policy
from .evaluate import evaluate
from .features import KnownFruits, feature_dim, feature_names, phi
from .likelihood import (ActionLikelihood, HeuristicLikelihood, MetaLikelihood, check_likelihood, get_likelihood,
                         likelihood_names, register_likelihood, shipped_checkpoint)
from .networks import CheckpointError, PolicyNet, load_checkpoint, policy_net_from_sb3, save_checkpoint
from .sb3 import SB3Actor, SB3Model, import_sb3_policy, load_sb3_model

__all__ = [
    "phi", "KnownFruits", "feature_dim", "feature_names",
    "ActionLikelihood", "MetaLikelihood", "HeuristicLikelihood", "get_likelihood", "check_likelihood",
    "shipped_checkpoint", "register_likelihood", "likelihood_names",
    "ActorPolicy", "RandomPolicy", "ImageActor", "BeliefActor", "load_actor", "default_target",
    "get_actor_policy", "actor_policy_names", "register_actor_policy",
    "evaluate", "PolicyNet", "load_checkpoint", "save_checkpoint", "CheckpointError",
    "SB3Actor", "SB3Model", "load_sb3_model", "import_sb3_policy", "policy_net_from_sb3",
]
