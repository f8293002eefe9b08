# QuickGrasp: two set-up commands on a fresh machine.
#   make demo   install, then plan a grasp on the embedded default and write pictures
#   make test   install, then run the test suite
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
OUT ?= out/demo
PYTEST_ARGS ?=

export MUJOCO_GL ?= osmesa
export PYOPENGL_PLATFORM ?= osmesa

.PHONY: install demo test test-all bench clean system-deps

system-deps:
	@bash scripts/install_system_deps.sh

$(STAMP): pyproject.toml scripts/install_system_deps.sh
	@bash scripts/install_system_deps.sh
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[sim,dev]"
	@touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/quickgrasp demo --out $(OUT)

# CI and `make test`: everything but the long physics runs, plus the few slow
# ones tagged `ci` (see tests/conftest.py).
test: $(STAMP)
	$(PY) -m pytest -q $(PYTEST_ARGS)

test-all: $(STAMP)
	$(PY) -m pytest -q --runslow $(PYTEST_ARGS)

bench: $(STAMP)
	$(PY) scripts/bench_planner.py --out out/bench
	$(PY) scripts/bench_sim.py --out out/bench
	$(PY) scripts/bench_batch.py --out out/bench

clean:
	rm -rf out build *.egg-info .pytest_cache
