"""Constructed episodes for the belief-feedback cases of the paper's section 5.2."""

from __future__ import annotations

from ..world import Scenario, WorldConfig, replay

FWD, BACK, CW, CCW, NOOP = 0, 1, 2, 3, 4


def sweep_past_target(config: WorldConfig | None = None):
    """(a) Inside the observer's area, the edge of the actor's cone passes over an apple (also in
    the area) for one step; the actor turns back the other way and walks off."""
    cfg = config or WorldConfig()
    sc = Scenario.from_dict({
        "fruits": [{"kind": "apple", "cell": [3, 15]}, {"kind": "apple", "cell": [6, 23]},
                   {"kind": "pear", "cell": [0, 1]}, {"kind": "pear", "cell": [6, 0]}],
        "actor": {"cell": [3, 12], "heading_deg": 90}}, cfg)
    actions = [CW, CW, CCW, CCW, CCW, FWD, FWD, FWD, NOOP]
    return replay(sc, actions, cfg, target="pear", policy="constructed:sweep_past_target")


def excursion_right(config: WorldConfig | None = None):
    """(b) The actor walks east out of the observer's area, turns round out of sight, and comes
    back heading west through the area."""
    cfg = config or WorldConfig()
    sc = Scenario.from_dict({
        "fruits": [{"kind": "apple", "cell": [0, 1]}, {"kind": "apple", "cell": [6, 2]},
                   {"kind": "pear", "cell": [0, 3]}, {"kind": "pear", "cell": [6, 4]}],
        "actor": {"cell": [3, 13], "heading_deg": 0}}, cfg)
    actions = [FWD] * 7 + [CW] * 8 + [FWD] * 10
    return replay(sc, actions, cfg, target="apple", policy="constructed:excursion_right")
