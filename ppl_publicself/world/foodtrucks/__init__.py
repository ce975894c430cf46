"""The food-truck campus of Baker et al. (2017): grid, wall, parking spots, isovist, scenarios.

>>> from ppl_publicself.world import foodtrucks
>>> data = foodtrucks.load("path/to/BToM")        # a clone of clbaker/BToM (never shipped)
>>> sc = data.scenario(1); sc.path[:3]
"""

from .campus import ACTIONS, FAR_OPTIONS, TRUCKS, Campus, World
from .data import BETAS, EXCLUDED, BakerData, Scenario, load
from .isovist import N_OBS, NOT_SEEN, observation_table, visible_fraction
from .render import draw_scenario

__all__ = ["ACTIONS", "TRUCKS", "FAR_OPTIONS", "World", "Campus", "Scenario", "BakerData", "load", "BETAS",
           "EXCLUDED", "visible_fraction", "observation_table", "N_OBS", "NOT_SEEN", "draw_scenario"]
