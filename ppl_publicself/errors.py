"""Errors raised for a user's input: each names the field, the value and the fix."""

from __future__ import annotations

__all__ = ["InputError", "ScenarioError", "EpisodeError", "ConfigError"]


class InputError(ValueError):
    """A user-supplied value is not allowed.

    Attributes
    ----------
    field:
        Dotted path of the offending field, e.g. ``"fruits[2].cell"``.
    value:
        The value that was given.
    hint:
        What is allowed, or what to do instead.
    """

    def __init__(self, field: str, value, hint: str, *, source: str | None = None):
        self.field = field
        self.value = value
        self.hint = hint
        self.source = source
        where = f"{source}: " if source else ""
        super().__init__(f"{where}{field} = {value!r}: {hint}")


class ScenarioError(InputError):
    """A scenario (fruit layout and actor start) is malformed."""


class EpisodeError(InputError):
    """An episode file is malformed or inconsistent with its own actions."""


class ConfigError(InputError):
    """A world setting is out of range."""
