# QuickGrasp: two set-up commands on a fresh machine.
#   make demo   install, then run the bottle scenario in physics (plan, IK, close, lift) with a video
#   make test   install, then run the test suite
#   make lint   ruff (lint + format check) and mypy, as CI runs them before the tests
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
OUT ?= out/demo
PYTEST_ARGS ?=

export MUJOCO_GL ?= osmesa
export PYOPENGL_PLATFORM ?= osmesa

.PHONY: install demo demo-planner lint test test-all bench experiments clean system-deps

system-deps:
	@bash scripts/install_system_deps.sh

$(STAMP): pyproject.toml scripts/install_system_deps.sh quickgrasp/_native.c
	@bash scripts/install_system_deps.sh
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[sim,dev]"
	@touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/quickgrasp-sim run scenarios/bottle.toml --out $(OUT) --trials 1 --video --overwrite
	@echo "summary: $(OUT)/summary.json   trials: $(OUT)/trials.jsonl   picture: $(OUT)/trial_000_grasp.png   video: $(OUT)/trial_000.mp4"
	@echo "the installed commands: $(VENV)/bin/quickgrasp, $(VENV)/bin/quickgrasp-sim (or: . $(VENV)/bin/activate)"

# The planner alone on the embedded box: cloud, plan JSON and the 3-panel picture.
demo-planner: $(STAMP)
	$(VENV)/bin/quickgrasp demo --out out/demo-planner

# Lint (ruff rules and formatting) and types (mypy on quickgrasp and sim); settings in pyproject.toml.
lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/mypy

# CI and `make test`: everything but the long physics runs, plus the few slow
# ones tagged `ci` (see tests/conftest.py).
test: $(STAMP)
	$(PY) -m pytest -q $(PYTEST_ARGS)

# Everything, with the slow tier: whole trials of every shipped scenario with both planners (each
# repeated exactly) and a real batch SIGKILLed and resumed (local and Ray backends).
test-all: $(STAMP)
	$(PY) -m pytest -q --runslow $(PYTEST_ARGS)

bench: $(STAMP)
	$(PY) scripts/bench_planner.py --out out/bench
	$(PY) scripts/bench_sim.py --out out/bench
	$(PY) scripts/bench_batch.py --out out/bench

# The paper's box / bottle / ellipsoid experiment in physics (about a minute); the last run is in docs/.
experiments: $(STAMP)
	$(PY) scripts/paper_experiments.py --out out/experiments

clean:
	rm -rf out build *.egg-info .pytest_cache
