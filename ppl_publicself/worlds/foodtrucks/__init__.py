"""The food-truck world of Baker et al. (2017), in one package.

* the campus (:mod:`.campus`: grid, wall, parking spots; :mod:`.isovist`: what a student sees;
  :mod:`.data`: the original's scenarios and people's ratings, read from ``--data``; :mod:`.render`);
* the student's planner (:mod:`.planning`: value iteration over beliefs);
* the theory-of-mind models (:mod:`.model`: BToM, TrueBelief, NoCost, PublicSelf, written as a
  program the shared :class:`~ppl_publicself.inference.Enumeration` runs) and their inference
  along a path (:mod:`.infer`);
* the comparison with people and with the original's predictions (:mod:`.paper`).

>>> from ppl_publicself.worlds import foodtrucks
>>> data = foodtrucks.load("path/to/BToM")        # a clone of clbaker/BToM (never shipped)
>>> sc = data.scenario(1); sc.path[:3]
"""

from .campus import ACTIONS, FAR_OPTIONS, TRUCKS, Campus, World
from .data import BETAS, EXCLUDED, BakerData, TruckScenario, load
from .infer import final, infer_scenario, sweep
from .isovist import N_OBS, NOT_SEEN, observation_table, visible_fraction
from .model import FOODTRUCK_MODELS, FoodTruckModel, FoodTruckPosterior, FoodTruckSpec, make_foodtrucks
from .planning import BeliefGrid, PlannerSettings, Solution, solve
from .render import draw_scenario

__all__ = ["ACTIONS", "TRUCKS", "FAR_OPTIONS", "World", "Campus", "TruckScenario", "BakerData", "load", "BETAS",
           "EXCLUDED", "visible_fraction", "observation_table", "N_OBS", "NOT_SEEN", "draw_scenario",
           "FOODTRUCK_MODELS", "FoodTruckSpec", "FoodTruckModel", "FoodTruckPosterior", "make_foodtrucks",
           "infer_scenario", "final", "sweep", "BeliefGrid", "PlannerSettings", "Solution", "solve"]
