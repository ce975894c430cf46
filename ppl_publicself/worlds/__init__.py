"""Further worlds, one package each: its environment, planner, model and comparison with people.

* :mod:`ppl_publicself.worlds.foodtrucks`: the food-truck campus of Baker et al. (2017).
* :mod:`ppl_publicself.worlds.showing`: the colour grid of Ho et al.'s (2016, 2018) showing vs doing task.

The fruit field of the paper (Fukuchi et al. 2018) is the package's own world: its anatomy is the
top level (:mod:`~ppl_publicself.world`, :mod:`~ppl_publicself.policies`,
:mod:`~ppl_publicself.models`, :mod:`~ppl_publicself.paper`). Every world's model implements the
engines' protocol (:class:`~ppl_publicself.inference.interface.SequentialModel`), so the shared
engines (:mod:`ppl_publicself.inference`) run them all.
"""
