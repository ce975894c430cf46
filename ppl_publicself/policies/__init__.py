"""How agents act: the actor's own policies and the action likelihoods the models use.

An actor policy is any object with ``reset(seed)`` and ``act(observation, info) -> int``;
:func:`get_actor_policy` builds the shipped ones by name.
"""

from .base import ActorPolicy, RandomPolicy, actor_policy_names, get_actor_policy

__all__ = ["ActorPolicy", "RandomPolicy", "get_actor_policy", "actor_policy_names"]
