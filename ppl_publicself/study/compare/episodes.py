"""The episodes judged: the six shipped ones and any given as files."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable

from ...errors import InputError

__all__ = ["default_episodes", "load_episodes", "episode_type"]


def default_episodes() -> dict:
    """The six shipped episodes, by name."""
    from ...paper.episodes import SHIPPED, shipped_episode

    return {name: shipped_episode(name) for name in SHIPPED}


def load_episodes(paths: Iterable[str | os.PathLike] = (), *, shipped: bool = True) -> dict:
    """The shipped episodes (unless ``shipped=False``) plus episode files ``paths``; an episode's
    name is its ``name`` field, else its file name without ``.json``. Two episodes of one name are
    refused."""
    from ...world.episode import Episode

    eps = default_episodes() if shipped else {}
    for p in paths:
        p = Path(p)
        if not p.is_file():
            raise InputError("--episodes", str(p), "no such episode file; give the path of an episode JSON "
                                                    "(`publicself simulate ... --out FILE.json` writes one)")
        ep = Episode.load(p)
        name = str(ep.meta.get("name") or p.stem)
        if name in eps:
            raise InputError("--episodes", str(p), f"an episode named {name!r} is already known (shipped, or an earlier "
                                                    "file); rename the file or set its 'name' field")
        ep.meta["name"] = name
        eps[name] = ep
    return eps


def episode_type(ep) -> str:
    """The episode's type (``simple``, ``misleading``, ``blind``) from its ``episode_type`` field, else ``untyped``."""
    return str(ep.meta.get("episode_type") or "untyped")
