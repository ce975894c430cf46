"""Every benchmark script still loads against the package as it is now (modules move; a
benchmark that only breaks when someone runs it would go unnoticed): each is run as a module
named other than ``__main__``, which imports what it needs and defines its functions without
running them."""

from __future__ import annotations

import runpy
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
SCRIPTS = sorted(p for p in BENCH.glob("*.py") if not p.name.startswith("_"))


def test_there_are_benchmarks():
    assert len(SCRIPTS) >= 5


@pytest.mark.parametrize("path", SCRIPTS, ids=[p.name for p in SCRIPTS])
def test_benchmark_script_loads(path):
    assert 'if __name__ == "__main__":' in path.read_text(), f"{path.name} runs on import"
    namespace = runpy.run_path(str(path), run_name="benchmark_under_test")
    assert callable(namespace.get("main")), f"{path.name} has no main()"
