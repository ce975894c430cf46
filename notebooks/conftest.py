"""Notebooks that need outside data run where it is, and say where to get it where it is not.

``06_food_trucks.ipynb`` reads Baker et al.'s (2017) files and ``07_showing.ipynb`` Ho et al.'s
(2016, 2018), which have no licence and are not shipped: from ``$BAKER2017_DATA`` (``$HO2016_DATA``),
else ``../shared/data/baker2017`` (``ho2016``) beside the repository (as the notebooks themselves look). Outside CI a clone without them skips the notebook with that message;
under CI (``CI`` set to anything but ``local``) it never skips."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

NEEDS = {"06_food_trucks.ipynb": ("BAKER2017_DATA", Path(__file__).resolve().parents[1].parent / "shared" / "data"
                                  / "baker2017", "stimuli.mat",
                                  "Baker et al.'s data: git clone https://github.com/clbaker/BToM and set "
                                  "BAKER2017_DATA to its folder of .mat files (or put it at ../shared/data/baker2017)"),
         "07_showing.ipynb": ("HO2016_DATA", Path(__file__).resolve().parents[1].parent / "shared" / "data" / "ho2016",
                              "grids.json",
                              "Ho et al.'s (2016, 2018) data, not shipped (no licence): set HO2016_DATA to a copy "
                              "(see docs/showing.md), or put it at ../shared/data/ho2016")}


def pytest_collection_modifyitems(config, items):
    if os.environ.get("CI", "") not in ("", "local"):
        return
    for item in items:
        need = NEEDS.get(Path(str(item.fspath)).name)
        if need is None:
            continue
        var, default, probe, how = need
        folder = Path(os.environ.get(var, default))
        if not (folder / probe).is_file():
            item.add_marker(pytest.mark.skip(reason=f"{Path(str(item.fspath)).name} needs {folder}: {how}"))
