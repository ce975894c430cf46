"""Installed plug-ins: Python entry points by group, name to entry point (loaded on first use
by the registry that asks)."""

from __future__ import annotations

from importlib.metadata import EntryPoint, entry_points

__all__ = ["installed"]


def installed(group: str) -> dict[str, EntryPoint]:
    """The entry points of ``group`` (e.g. ``ppl_publicself.perspectives``) by name."""
    return {ep.name: ep for ep in entry_points(group=group)}
