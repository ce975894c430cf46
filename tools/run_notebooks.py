"""Execute notebooks in place and save them with their outputs, as the docs show them.

    python tools/run_notebooks.py notebooks/*.ipynb        (what ``make notebooks`` runs)

``CI`` is unset (the notebooks' full particle counts); execution timestamps are dropped, a run of
prints is one output, and the fresh ids of HTML reprs are numbered, so an unchanged notebook
regenerates byte for byte. ``tests/test_notebooks.py`` checks what is committed."""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

UUID = re.compile(r"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}")


def regenerate(path):
    """Execute one notebook in place (in its folder) and save it with its outputs."""
    import nbformat
    from nbclient import NotebookClient

    path = Path(path)
    nb = nbformat.read(path, as_version=4)
    NotebookClient(nb, timeout=600, kernel_name="python3", record_timing=False,
                   resources={"metadata": {"path": str(path.resolve().parent)}}).execute()
    ids = {}  # HTML reprs (xarray, arviz) name their elements by fresh uuid4s: number them instead
    def stable(m):
        return ids.setdefault(m.group(0), f"00000000-0000-4000-8000-{len(ids):012d}")

    for cell in nb.cells:
        cell.metadata.pop("execution", None)
        if cell.cell_type != "code":
            continue
        outputs = []
        for out in cell.outputs:  # one stream output per name and run of prints, however the kernel cut it
            if out.output_type == "stream" and outputs and outputs[-1].output_type == "stream" \
                    and outputs[-1].name == out.name:
                outputs[-1].text += out.text
                continue
            if "text/html" in out.get("data", {}):
                out.data["text/html"] = UUID.sub(stable, out.data["text/html"])
            outputs.append(out)
        cell.outputs = outputs
    nbformat.write(nb, path)


if __name__ == "__main__":
    os.environ.pop("CI", None)  # the docs' particle counts
    os.environ["PYTHONWARNINGS"] = ",".join(  # tqdm.auto (imported by pyro) in a kernel without ipywidgets
        filter(None, [os.environ.get("PYTHONWARNINGS"), "ignore:IProgress not found"]))
    for p in sys.argv[1:]:
        print("executing", p, flush=True)
        regenerate(p)
