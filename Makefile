# Two commands do everything on a fresh machine: `make demo` and `make test`.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
PACKAGES := $(wildcard ros2_ws/src/auv_*)

# DDS stays on this machine, whatever the caller's environment says.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export MPLBACKEND := Agg
# Python writes its bytecode caches (git-ignored) whatever the caller's environment says: with
# PYTHONDONTWRITEBYTECODE set, each of the suite's several hundred processes compiles every
# workspace module it imports from source again.
unexport PYTHONDONTWRITEBYTECODE

.PHONY: setup optimizers lint test test-fast coverage demo bench bench-peers test-peers clean

setup: $(STAMP)

# The planner's optimizers extra (Nevergrad): the suite checks the plug-in adapter against it,
# and the benchmarks fly it. `make demo` does without.
OPTIMIZERS_STAMP := $(VENV)/.optimizers

optimizers: $(OPTIMIZERS_STAMP)

$(OPTIMIZERS_STAMP): $(STAMP)
	$(BIN)/python -m pip install -q -e 'ros2_ws/src/auv_planner[optimizers]'
	touch $@

$(STAMP): requirements.txt $(foreach p,$(PACKAGES),$(p)/setup.py $(p)/package.xml)
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -r requirements.txt
	$(BIN)/python -m pip install -q $(foreach p,$(PACKAGES),-e $(p))
	touch $@

lint: setup
	$(BIN)/ruff check .
	$(BIN)/mypy

# pytest-xdist workers, a ROS domain each. Tests that share a costly fixture stay on one worker
# (conftest.py), handed out in conftest.py's order, the long modules first. The whole suite runs
# four workers on two cores: much of a topic-level test waits (for discovery, a paced flight, a
# process's exit), and another worker's test fills the wait; six overload the host.
# `make test-fast` leaves out the slow tier (whole missions, campaigns): in-process work, where
# two workers are as many as the cores and each more worker only collects the suite again.
PYTEST := $(BIN)/python -m pytest --dist loadgroup --no-loadscope-reorder
WORKERS := 4

# The fifteen slowest tests at the end of every run: where a contributor's wait goes.
test: setup optimizers lint
	$(PYTEST) -n $(WORKERS) --durations=15

test-fast: setup optimizers
	$(PYTEST) -n 2 -m 'not slow'

# Line coverage of the whole suite, the processes it starts included: every interpreter of the
# venv starts coverage when COVERAGE_PROCESS_START names the config (a .pth hook). Untimed.
COVERAGE_PTH = import os; exec("import coverage; coverage.process_startup()") if os.environ.get("COVERAGE_PROCESS_START") else None

coverage: setup optimizers
	$(BIN)/python -c 'import sysconfig, pathlib, sys; pathlib.Path(sysconfig.get_paths()["purelib"], "auv_coverage.pth").write_text(sys.argv[1] + "\n")' '$(COVERAGE_PTH)'
	rm -rf .coverage-data
	-COVERAGE_PROCESS_START=$(CURDIR)/.coveragerc AUV_COVERAGE_DIR=$(CURDIR)/.coverage-data $(PYTEST) -n $(WORKERS) -q -p no:cacheprovider
	AUV_COVERAGE_DIR=$(CURDIR)/.coverage-data $(BIN)/coverage combine -q
	AUV_COVERAGE_DIR=$(CURDIR)/.coverage-data $(BIN)/coverage report | tail -n 1

demo: setup
	$(BIN)/python -m auv_bringup.demo

bench: setup optimizers
	$(BIN)/auv-bench planners --out out/bench-planners
	$(BIN)/auv-bench tracking
	$(BIN)/auv-bench formation --out out/bench-formation
	$(BIN)/auv-bench mission --out out/bench-mission

# MEALPY, PyGAD and OMPL side by side: their own venv, since mealpy pins numpy <= 1.26.
PEERS_VENV := .venv-peers
PEERS_STAMP := $(PEERS_VENV)/.installed

$(PEERS_STAMP): ros2_ws/src/auv_bench/setup.py ros2_ws/src/auv_planner/setup.py
	test -x $(PEERS_VENV)/bin/python || $(PYTHON) -m venv $(PEERS_VENV)
	$(PEERS_VENV)/bin/python -m pip install -q --upgrade pip
	$(PEERS_VENV)/bin/python -m pip install -q -e ros2_ws/src/auv_common \
		-e ros2_ws/src/auv_planner -e 'ros2_ws/src/auv_bench[peers]' pytest==9.2.0
	touch $@

bench-peers: $(PEERS_STAMP)
	$(PEERS_VENV)/bin/auv-bench peers --out out/bench-peers

# The adapters against the real MEALPY, PyGAD and OMPL (not part of `make test`, which has none).
test-peers: $(PEERS_STAMP)
	$(PEERS_VENV)/bin/python -m pytest -q -p no:cacheprovider \
		ros2_ws/src/auv_bench/test/peers_libs_check.py

clean:
	rm -rf $(VENV) $(PEERS_VENV) build install log .pytest_cache .ruff_cache .coverage-data
