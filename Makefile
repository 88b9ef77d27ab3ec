# One venv for everything; each target creates it if missing.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
INSTALLED := $(VENV)/.installed
STAMP := $(VENV)/.installed-test

.PHONY: demo test bench lint clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(INSTALLED): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e '.[report,ops,jit]'
	touch $(INSTALLED)

$(STAMP): $(INSTALLED)
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

# The daemon, the UR5 client and the scripted person together for 30 s. The robot keeps to the
# kit it started in the left quadrant (no switch to the calmer quadrant), so the person's path
# through the left warning and protective fields shows all three speed levels: 1.0, 0.5, 0.0.
# The HMI serves on 127.0.0.1:8080 meanwhile; the daemon prints its URL (docs/hmi.md).
demo: $(INSTALLED)
	$(BIN)/plc-runtime run configs/cell.yaml --scenario configs/scenarios/walk_through.yaml --robot \
		--set task.avoid_occupied_quadrants=false --log console --hmi 127.0.0.1:8080

test: $(STAMP)
	$(BIN)/python tests/run_suite.py

bench: $(STAMP)
	$(BIN)/python benchmarks/run_all.py

lint: $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[test,dev]'
	$(BIN)/ruff check plc_runtime tests benchmarks
	$(BIN)/mypy

clean:
	rm -rf $(VENV) out build *.egg-info
