"""Constructed episodes for the belief-feedback cases of the paper's section 5.2."""

from __future__ import annotations

from ..world import Scenario, WorldConfig, replay
from ..world.config import ObserverArea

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


def _edge_world(config: WorldConfig | None) -> WorldConfig:
    """The paper's field with the observer's area moved left (columns 2 to 10) and a view range of
    5 cells: most of the outside lies right of the area, and from inside the area the actor
    cannot see the far end of it, so what it may know of a fruit there comes from where it went
    while unseen."""
    return config or WorldConfig(view_range=5.0, observer_area=ObserverArea(cols=(2, 10)))


def _edge_scenario(cfg: WorldConfig, heading_deg: float):
    return Scenario.from_dict({
        "fruits": [{"kind": "apple", "cell": [0, 5]}, {"kind": "apple", "cell": [6, 1]},
                   {"kind": "pear", "cell": [3, 24]}, {"kind": "pear", "cell": [6, 0]}],
        "actor": {"cell": [3, 10], "heading_deg": heading_deg}}, cfg)


def back_out_and_return(config: WorldConfig | None = None):
    """The observer's edges, short: the actor, facing west (away from the right side), backs out
    of the observer's area on the right, comes straight back in and walks west. The far pear
    (fruit 2, cell [3, 24]) lies right of the area, out of the actor's range from inside it."""
    cfg = _edge_world(config)
    actions = [NOOP, BACK, BACK, FWD, FWD, FWD, FWD, NOOP]
    return replay(_edge_scenario(cfg, 180), actions, cfg, target="apple", policy="constructed:back_out_and_return")


def long_excursion_facing(config: WorldConfig | None = None):
    """The observer's edges, long: the actor walks east out of the observer's area facing the right
    side (where the far pear lies), stays out of sight for a while, turns round and comes back
    heading west."""
    cfg = _edge_world(config)
    actions = [FWD] * 10 + [NOOP] * 3 + [CW] * 8 + [FWD] * 12 + [NOOP]
    return replay(_edge_scenario(cfg, 0), actions, cfg, target="apple", policy="constructed:long_excursion_facing")
