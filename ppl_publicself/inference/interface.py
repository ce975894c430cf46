"""The contract between a model and the engines: :class:`SequentialModel`.

:class:`~ppl_publicself.inference.Enumeration` and :class:`~ppl_publicself.inference.SIS` are
written against this protocol only. A model is a Pyro program cut into steps: ``init`` samples a
static *hypothesis* (enumerated by Pyro at dim -2: the actor's intention, a desire, ...), then
for every step ``t`` the engines run the pieces of ``substeps(t)`` in order, each a Pyro fragment
that reads and writes a dict of per-particle state tensors. Every other discrete sample site is
expanded by the engines (into all its values, or, for SIS, some); observed sites and factors
weigh the particles. After each step the engines record the posterior over hypotheses and the
posterior means of ``summaries(state, t)``.

A model states what it is through the attributes below; it does not import the engines (the
protocol is structural: any object with these members is a model). Optional members refine what
the engines may do and are looked up with :func:`getattr`:

* ``state_radix`` (int): every state value lies in ``0 .. state_radix - 1`` (equal states are then
  found by packing them into one integer, fast);
* ``strata(state)`` ((N,) long): a label per state, the kind of explanation it is; SIS keeps
  representatives of every label when it drops states (see :class:`SIS`);
* ``exchangeable(t)`` (list of tuples of column indices) with ``lumped_key`` (str) and
  ``lumped_summaries`` (tuple of summary names): states whose ``state[lumped_key]`` differ only
  by a permutation of a group's columns are one state (an exact lumping); the summaries named
  are averaged over the group's columns;
* ``hypothesis_rationality`` ((K,) long): the rationality-grid index of every hypothesis, for
  ``p_rationality``;
* ``per_hypothesis_summaries`` (tuple of names): summaries of shape (N, K), averaged with the
  posterior over (state, hypothesis) rather than over states;
* ``posterior(engine, records, draws)``: builds the model's own result object from the engines'
  records (see :func:`records_keys`); without it the engines return the fruit field's
  :class:`~ppl_publicself.inference.Posterior`.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import torch

__all__ = ["SequentialModel", "check_model", "RECORD_KEYS"]

#: what the engines record per step (lists of length ``n_steps``), handed to ``posterior``
RECORD_KEYS = ("p_hypothesis", "p_intention", "p_rationality", "p_goal_directed", "means", "ess", "states",
               "log_evidence", "resampled", "se", "islands_eff")


@runtime_checkable
class SequentialModel(Protocol):
    """A model the engines can run (see the module's docstring for the optional members)."""

    #: a short label for progress bars and errors, e.g. ``"publicself/pi_meta"``
    name: str
    #: the number of steps the engines run
    n_steps: int
    #: the name of the hypothesis's sample site in ``init``
    hypothesis_site: str
    #: how many hypotheses ``init`` enumerates at dim -2
    n_hypotheses: int
    #: (K,) long: the answer each hypothesis gives to the question the posterior reports
    #: (``p_intention``: the intention; for a model whose hypotheses are the answers, ``arange(K)``)
    hypothesis_group: torch.Tensor
    #: per state key, how many event dims its tensors have after the particle dim
    state_event_dims: dict[str, int]

    def init(self, state: dict, num_particles: int) -> None:
        """Sample the hypothesis (site :attr:`hypothesis_site`) and set the initial state."""

    def substeps(self, t: int) -> list:
        """The pieces of step ``t``: objects with ``name``, ``fn(state)``, ``branching`` (values per
        active particle; 1 for a factor or an observation) and ``active(state)`` (bool mask or None)."""

    def summaries(self, state: dict, t: int) -> dict[str, torch.Tensor]:
        """Per-state quantities (N, ...) whose posterior means the engines record after step ``t``."""

    def observation(self, t: int) -> tuple[str, Any]:
        """The field and value of the evidence at step ``t`` (named when no hypothesis explains it)."""


def check_model(model) -> None:
    """Raise a :class:`TypeError` naming what ``model`` lacks of :class:`SequentialModel`."""
    missing = [k for k in ("name", "n_steps", "hypothesis_site", "n_hypotheses", "hypothesis_group",
                           "state_event_dims", "init", "substeps", "summaries", "observation")
               if not hasattr(model, k)]
    if missing:
        raise TypeError(f"{type(model).__name__} is not a model the engines can run: it lacks "
                        f"{', '.join(missing)} (see ppl_publicself.inference.interface.SequentialModel)")
