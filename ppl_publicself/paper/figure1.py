"""The paper's figure 1 in the fruit field: an actor that has an apple at hand and walks away from it.

In figure 1 the robot holds an apple and walks towards the back; its colleague, holding an apple
and a pear, says "Hey, you can get this", meaning the pear. In the fruit field an actor cannot
hold a fruit (touching one ends the episode), so "holding an apple" becomes "an apple right in
front of it, in the observer's sight": the actor starts two cells west of an apple in the middle
of the observer's area, facing it, waits a step, turns round (eight quarter-turns of 22.5
degrees) and walks west, away from it. The observer sees the actor see the apple and leave it,
so PublicSelf's ``iota2`` favours the pear (above 0.95 from step 0 with the shipped
``pi_meta``). The pears lie far west and the second apple far east, both outside the observer's
area. The colleague's apple and pear are objects it holds, not fruits in the field: as referents
they are ``apple`` and ``pear``.

``walk_away(target="pear")`` is the paper's story (the robot does not want the apple);
``target="apple"`` records the same actions for an actor that wants an apple after all (the
observer's reading, and the colleague's advice, are then mistaken).
"""

from __future__ import annotations

from ..world import Scenario, WorldConfig, replay

__all__ = ["walk_away", "FIGURE1_STEP", "FIGURE1_REFERENTS", "FIGURE1_UTTERANCE"]

FWD, BACK, CW, CCW, NOOP = 0, 1, 2, 3, 4

#: the step at which the colleague speaks: the actor has turned its back on the apple
FIGURE1_STEP = 8
#: what the colleague holds up
FIGURE1_REFERENTS = ("apple", "pear")
FIGURE1_UTTERANCE = "you can get this"


def walk_away(config: WorldConfig | None = None, *, target: str = "pear"):
    """The figure-1 episode (13 actions): wait facing the apple, turn round, walk four cells west."""
    cfg = config or WorldConfig()
    sc = Scenario.from_dict({
        "name": "figure1",
        "fruits": [{"kind": "apple", "cell": [3, 14]}, {"kind": "apple", "cell": [6, 23]},
                   {"kind": "pear", "cell": [0, 2]}, {"kind": "pear", "cell": [6, 1]}],
        "actor": {"cell": [3, 12], "heading_deg": 0}}, cfg)
    actions = [NOOP] + [CW] * 8 + [FWD] * 4
    ep = replay(sc, actions, cfg, target=target, policy="constructed:figure1")
    ep.meta["name"] = "figure1"
    return ep
