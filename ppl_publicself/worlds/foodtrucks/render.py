"""A picture of a food-truck scenario: the campus, the wall, the trucks and the student's path."""

from __future__ import annotations

import numpy as np

from .campus import TRUCKS
from .isovist import observation_table

__all__ = ["draw_scenario"]

_TRUCK_COLORS = {"K": "#c0392b", "L": "#2e86c1", "M": "#27ae60"}


def draw_scenario(scenario, ax=None, *, upto: int | None = None, isovist: bool = True, title: str | None = None):
    """Draw ``scenario`` on ``ax`` (a new figure if ``None``): grid, wall, the trucks of the true
    world (the far spot's possible contents in grey), the path up to step ``upto`` and, shaded,
    the cells from which the far spot is visible. Returns the axes."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    campus = scenario.campus
    if ax is None:
        _, ax = plt.subplots(figsize=(campus.cols * 0.5 + 0.5, campus.rows * 0.5 + 0.6))
    ax.set_xlim(1, campus.cols + 1)
    ax.set_ylim(1, campus.rows + 1)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    if isovist:
        seen = 1 - observation_table(campus)[scenario.world, :-1, 3]
        for c in np.flatnonzero(seen > 0):
            x, y = campus.worlds[0].cell(c)
            ax.add_patch(Rectangle((x, y), 1, 1, color="#f7dc6f", alpha=0.35 * seen[c], lw=0))
    for x in range(1, campus.cols + 2):
        ax.plot([x, x], [1, campus.rows + 1], color="#dddddd", lw=0.5)
    for y in range(1, campus.rows + 2):
        ax.plot([1, campus.cols + 1], [y, y], color="#dddddd", lw=0.5)
    for x, y, w, h in campus.walls:
        ax.add_patch(Rectangle((x, y), w, h, color="#34495e"))
    true = campus.worlds[scenario.world]
    for k, p in enumerate(true.trucks):
        if p is not None:
            ax.add_patch(Rectangle(p, 1, 1, color=_TRUCK_COLORS[TRUCKS[k]], alpha=0.9))
            ax.text(p[0] + 0.5, p[1] + 0.5, TRUCKS[k], ha="center", va="center", color="white", weight="bold")
    far = campus.far_spot()
    if far is not None and all(c != far for c in (true.index(*p) for p in true.trucks if p is not None)):
        fx, fy = true.cell(far)
        ax.text(fx + 0.5, fy + 0.5, "-", ha="center", va="center", color="grey", weight="bold")
    path = [c for c in scenario.path if c != campus.finished]
    if upto is not None:
        path = path[: upto + 1]
    xy = np.array([np.add(campus.worlds[0].cell(c), 0.5) for c in path])
    if len(xy):
        ax.plot(xy[:, 0], xy[:, 1], "-", color="black", lw=2)
        ax.plot(*xy[0], "o", color="black", ms=7)
        ax.plot(*xy[-1], "s" if scenario.finished and upto is None else ">", color="black", ms=7)
    ax.set_title(title if title is not None else f"scenario {scenario.number}", fontsize=9)
    return ax
