"""The actor-policy interface and the random policy."""

from __future__ import annotations

from typing import Any, Callable, Protocol, runtime_checkable

import numpy as np

from .._plugins import installed
from ..errors import InputError

__all__ = ["ActorPolicy", "RandomPolicy", "get_actor_policy", "actor_policy_names", "register_actor_policy"]


@runtime_checkable
class ActorPolicy(Protocol):
    """What drives the actor in a rollout: sees the first-person image strip and ``info``."""

    name: str

    def reset(self, seed: int | None = None) -> None: ...

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> int: ...


class RandomPolicy:
    """Uniformly random actions from its own seeded generator."""

    name = "random"

    def __init__(self, seed: int | None = None):
        self.reset(seed)

    def reset(self, seed: int | None = None) -> None:
        self._rng = np.random.default_rng(seed)

    def act(self, observation, info) -> int:
        return int(self._rng.integers(0, 5))


#: name -> factory(target=..., config=...); the shipped policies register in ``actors.py``
_REGISTRY: dict[str, Callable[..., ActorPolicy]] = {"random": lambda target=None, config=None: RandomPolicy()}


def register_actor_policy(name: str, factory: Callable[..., ActorPolicy]) -> None:
    """Make ``factory(target=..., config=...)`` available under ``name`` to
    :func:`get_actor_policy`, :func:`~ppl_publicself.policies.load_actor` and the CLI.

    ``name`` is an identifier (it is written on the command line, e.g. ``--policy my_actor``) and
    ``factory`` a callable; anything else is an :class:`InputError`."""
    if not isinstance(name, str) or not name.isidentifier():
        raise InputError("name", name, "an actor policy's name is an identifier, e.g. 'my_actor'")
    if not callable(factory):
        raise InputError("factory", factory, "a callable factory(target=..., config=...) returning an ActorPolicy")
    _REGISTRY[name] = factory


POLICY_ENTRY_POINTS = "ppl_publicself.policies"


def actor_policy_names() -> list[str]:
    """The named actor policies: built in, registered, or installed as entry points in the group
    ``ppl_publicself.policies`` (each a factory ``(target=..., config=...) -> ActorPolicy``)."""
    return sorted(set(_REGISTRY) | set(installed(POLICY_ENTRY_POINTS)))


def get_actor_policy(name: str, *, target: str | None = None, config=None) -> ActorPolicy:
    """Build a named actor policy (``"random"``, ``"pi_a"``, ...) for ``target`` in ``config``."""
    if name not in _REGISTRY and name in (eps := installed(POLICY_ENTRY_POINTS)):
        register_actor_policy(name, eps[name].load())
    if name not in _REGISTRY:
        raise InputError("policy", name, f"unknown policy; choose one of {', '.join(actor_policy_names())} "
                         "or give a .pt checkpoint or a stable-baselines3 .zip model path")
    return _REGISTRY[name](target=target, config=config)
