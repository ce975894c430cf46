"""The "showing vs doing" world of Ho et al. (2016, 2018): teaching by demonstration.

* the task (:mod:`.grid`: the 6 x 5 colour grid, the 8 reward functions, moves and rewards;
  :mod:`.env`: a gymnasium environment; :mod:`.data`: people's demonstrations and learners'
  judgments, read from ``--data``, never shipped);
* the *doing* actor (:mod:`.planning`: value iteration and a Boltzmann policy);
* the *showing* actor (:mod:`.showing`: planning in the naive observer's belief MDP, exactly to a
  horizon) and the sophisticated observer that inverts it;
* the observers (:mod:`.observer`: the naive and the sophisticated observer as models the shared
  :class:`~ppl_publicself.inference.Enumeration` runs; :mod:`.infer` runs them);
* the comparison with people (:mod:`.fit`: held-out fits of both actors per demonstration and the
  observers' P(safe) per judgment; :mod:`.study`: ``publicself showing``'s run and files;
  :mod:`.report`: its report and figure).

>>> from ppl_publicself.worlds import showing
>>> data = showing.load("path/to/ho2016")                     # the data folder (never shipped)
>>> post = showing.naive_posterior(data.grid, data.demonstrations[0], beta=12.5)
>>> post.p_safe[-1]                                            # P(orange, purple, cyan safe)
"""

from .data import Demonstration, Judgment, Participant, ShowingData, load
from .env import ShowingEnv
from .grid import ACTIONS, COLOURS, RF_CODES, Grid, Rewards, rf_safe
from .infer import naive_posterior, observe
from .observer import ObserverModel, ShowingPosterior, action_table, naive_observer
from .planning import TEMP_008_BETA, DoingActor, boltzmann, brute_force_q, value_iteration
from .showing import ShowingActor, ShowingSettings, discretised_q, naive_beliefs, sophisticated_observer

__all__ = ["ACTIONS", "COLOURS", "RF_CODES", "Grid", "Rewards", "rf_safe", "ShowingEnv", "Demonstration", "Judgment",
           "Participant", "ShowingData", "load", "DoingActor", "value_iteration", "boltzmann", "brute_force_q",
           "TEMP_008_BETA", "ObserverModel", "ShowingPosterior", "action_table", "naive_observer", "observe",
           "naive_posterior", "ShowingActor", "ShowingSettings", "discretised_q", "naive_beliefs",
           "sophisticated_observer"]
