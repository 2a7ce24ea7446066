# The README's two commands. Each creates .venv on first use and is idempotent:
# the stamp file records that the install for the current pyproject.toml is done. The dev
# install includes the example family package (examples/user_families), which the tests use,
# and installs the versions in constraints.txt, the set the suite last passed with.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-dev
EXAMPLE := examples/user_families

.PHONY: demo test test-slow figures-deep calibration benchmarks-doc clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml constraints.txt $(EXAMPLE)/pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[dev]' -e $(EXAMPLE)
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/lmclsvi demo

test: $(STAMP)
	$(BIN)/python -m pytest -q -n 2

# Every committed deep-RL figure, redrawn from its CSV and sweep file (docs/results).
figures-deep: $(STAMP)
	$(BIN)/python -m paper_figures.committed

# The exploration study's calibration without learning (pets.calibration, a few minutes per
# arm on 2 cores) and its figure: docs/results/exploration_calibration.csv, docs/figures/.
calibration: $(STAMP)
	$(BIN)/python -m pets.calibration --out docs/results/exploration_calibration.csv
	$(BIN)/python -m paper_figures.exploration_calibration

test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -m slow

# docs/benchmarks.md from the benchmark scripts' JSON (docs/benchmarks/*.json) and its prose.
benchmarks-doc:
	$(PYTHON) benchmarks/render.py

clean:
	rm -rf $(VENV) build *.egg-info $(EXAMPLE)/*.egg-info
