"""One piece of a model's step, the unit the engines run (:class:`Substep`); shared by every world."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import torch


__all__ = ["Substep"]


@dataclass(frozen=True)
class Substep:
    """One piece of the program's step ``t``: a Pyro fragment ``fn(state)`` and, for engines that
    expand it into every value of its choice, how many values each active particle may take
    (``branching``) and which particles have a choice at all (``active(state)``: a bool mask, or
    ``None`` for all of them)."""

    name: str
    fn: Callable[[dict], None]
    branching: int = 1
    active: Callable[[dict], torch.Tensor | None] = lambda state: None
