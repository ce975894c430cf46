# Two commands: `make demo` runs the main job, `make test` runs the tests.
# Both create .venv and install the package (with dev extras) under constraints.txt.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
JOBS   ?= 2

.PHONY: demo test test-all bench docs notebooks install clean

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt torch==2.13.0
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[dev]'
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/publicself demo --out demo_out

# CI=local unless CI is set: the browser test then skips (saying why) when no chromium is found;
# under .ci/run (CI=true) it never skips.
# the tests run in JOBS processes (pytest-xdist), whole files to one process so module fixtures are built once
test: $(STAMP)
	CI=$${CI:-local} $(BIN)/python -m pytest -q -rs -n $(JOBS) --dist loadfile

test-all: $(STAMP)
	$(BIN)/python -m pytest -q -m '' -n $(JOBS) --dist loadfile

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_world.py
	$(BIN)/python benchmarks/bench_policies.py
	$(BIN)/python benchmarks/bench_workers.py
	$(BIN)/python benchmarks/bench_overhead.py
	$(BIN)/python benchmarks/bench_inference.py

# Refill the generated blocks of README.md and docs/ from benchmarks/results/, then build the site (site/).
docs: $(STAMP)
	$(BIN)/python tools/gen_docs.py
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict

# Execute every notebook in place and save it with its outputs, as the docs show them (CI unset:
# the full particle counts; no execution timestamps, so an unchanged notebook regenerates unchanged).
notebooks: $(STAMP)
	$(BIN)/python tools/run_notebooks.py notebooks/*.ipynb

clean:
	rm -rf $(VENV) demo_out .pytest_cache
