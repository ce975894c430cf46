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
