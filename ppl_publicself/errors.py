"""Errors raised for a user's input: each names the field, the value and the fix."""

from __future__ import annotations

__all__ = ["InputError", "ScenarioError", "EpisodeError", "ConfigError"]

_MESSAGE_ONLY = object()  # InputError(message): see InputError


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

    ``InputError(message)`` with a finished message alone is allowed too: that is how Pyro's
    ``poutine.trace`` re-raises an exception from inside a model (``type(e)(message + shapes)``,
    ``from e``). Such an error takes ``field``, ``value``, ``hint`` and ``source`` from the
    error it was rebuilt from (its ``__cause__``), or ``None`` if there is none.
    """

    def __init__(self, field: str, value=_MESSAGE_ONLY, hint: str | None = None, *, source: str | None = None):
        if value is _MESSAGE_ONLY and hint is None and source is None:
            self._own = None
            super().__init__(field)
            return
        if value is _MESSAGE_ONLY or hint is None:
            raise TypeError("InputError(field, value, hint) needs all three (or one finished message)")
        self._own = (field, value, hint, source)
        where = f"{source}: " if source else ""
        super().__init__(f"{where}{field} = {value!r}: {hint}")

    def _part(self, i: int):
        if self._own is not None:
            return self._own[i]
        cause = self.__cause__
        return cause._part(i) if isinstance(cause, InputError) else None

    field = property(lambda self: self._part(0), doc="Dotted path of the offending field.")
    value = property(lambda self: self._part(1), doc="The value that was given.")
    hint = property(lambda self: self._part(2), doc="What is allowed, or what to do instead.")
    source = property(lambda self: self._part(3), doc="The file the value came from, if any.")

    def original(self) -> "InputError":
        """The error this one was rebuilt from by Pyro (itself if it was not)."""
        err = self
        while err._own is None and isinstance(err.__cause__, InputError):
            err = err.__cause__
        return err

    def __reduce__(self):  # pickle (multiprocessing) keeps the field, the value and the hint
        if self._own is None:
            return type(self), self.args
        field, value, hint, source = self._own
        return _rebuild, (type(self), field, value, hint, source)


def _rebuild(cls, field, value, hint, source):
    return cls(field, value, hint, source=source)


class ScenarioError(InputError):
    """A scenario (fruit layout and actor start) is malformed."""


class EpisodeError(InputError):
    """An episode file is malformed or inconsistent with its own actions."""


class ConfigError(InputError):
    """A world setting is out of range."""
