"""The notebooks are committed with their outputs (`make notebooks` writes them): a cheap check of what
was committed, without running anything. Run as a script, this module is what `make notebooks` runs:

    python tests/test_notebooks.py notebooks/*.ipynb

It executes each notebook in place, in its own folder, as the docs show it: with ``CI`` unset (the
notebooks take smaller particle counts when ``CI`` is set, as under the test suite), without the
warning that tqdm gives in a kernel without ipywidgets (its text carries the machine's venv path),
and without the per-run execution timestamps, so that regenerating unchanged notebooks changes nothing.
"""

import json
import re
from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))
MACHINE_PATH = re.compile(r"/(work|root|home|tmp)/")
MAX_BYTES = 2_000_000
UUID = re.compile(r"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}")


def _load(path):
    with open(path, encoding="utf-8") as f:
        return json.load(f)


def _code_cells(nb):
    return [c for c in nb["cells"] if c["cell_type"] == "code" and "".join(c["source"]).strip()]


def test_there_are_notebooks():
    assert NOTEBOOKS


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_committed_with_outputs(path):
    """Every code cell ran, in order, none failed, and the notebook shows something."""
    cells = _code_cells(_load(path))
    counts = [c.get("execution_count") for c in cells]
    assert counts == list(range(1, len(cells) + 1)), f"{path.name}: not executed top to bottom (make notebooks)"
    assert any(c["outputs"] for c in cells), f"{path.name}: no outputs (make notebooks)"
    errors = [i for i, c in enumerate(cells) for o in c["outputs"] if o["output_type"] == "error"]
    assert not errors, f"{path.name}: error outputs in code cells {errors}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_outputs_are_portable(path):
    """No absolute machine paths in outputs, no per-run timestamps, and a reasonable size."""
    nb = _load(path)
    for i, c in enumerate(_code_cells(nb)):
        m = MACHINE_PATH.search(json.dumps(c["outputs"]))
        assert m is None, f"{path.name}, code cell {i}: an absolute path ({m and m.group(0)}...) in its outputs"
        assert "execution" not in c.get("metadata", {}), f"{path.name}, code cell {i}: execution timestamps"
    assert path.stat().st_size < MAX_BYTES, f"{path.name}: {path.stat().st_size} bytes"



def test_the_data_notebook_says_where_to_get_its_data_where_it_is_not(tmp_path, monkeypatch):
    """Issue 24: on a clone with nothing beside it the food-truck notebook failed `make test`.
    Without its data it is skipped with the place to get it (outside CI: ``CI`` unset or
    ``local``); under CI it is never skipped. The notebooks' own collection hook, called as
    pytest calls it."""
    from importlib.util import module_from_spec, spec_from_file_location

    folder = NOTEBOOKS[0].parent
    spec = spec_from_file_location("notebooks_conftest", folder / "conftest.py")
    conf = module_from_spec(spec)
    spec.loader.exec_module(conf)

    class Item:
        fspath = folder / "06_food_trucks.ipynb"

        def __init__(self):
            self.markers = []

        def add_marker(self, m):
            self.markers.append(m)

    monkeypatch.setenv("BAKER2017_DATA", str(tmp_path / "nothing"))
    for ci, skipped in (("local", True), ("", True), ("true", False)):
        monkeypatch.setenv("CI", ci)
        item = Item()
        conf.pytest_collection_modifyitems(None, [item])
        assert bool(item.markers) == skipped, ci
        if skipped:
            reason = item.markers[0].kwargs["reason"]
            assert "github.com/clbaker/BToM" in reason and "BAKER2017_DATA" in reason and "nothing" in reason
    (tmp_path / "nothing").mkdir()
    (tmp_path / "nothing" / "stimuli.mat").write_bytes(b"")
    monkeypatch.setenv("CI", "local")
    item = Item()
    conf.pytest_collection_modifyitems(None, [item])
    assert item.markers == []  # where the data is, it runs
