# The two commands: `make demo` and `make test` (each sets the environment up first if needed).
# `make test-fast` runs the unit tests only; `make test-sim` and `make test-ros` the other groups.
VENV   := .venv
PYTHON := $(VENV)/bin/python
# Parallel tests (pytest-xdist). More workers than cores pay: the ROS tests mostly wait.
# --dist loadgroup keeps the tests that share a module fixture on one worker (test/conftest.py).
JOBS   ?= 3
# The unit tests only compute: one worker per core (a third one builds the shared NLPs again).
FAST_JOBS ?= 2
XDIST  := --dist loadgroup --no-loadscope-reorder
PYTEST := $(PYTHON) -m pytest -q -ra -n $(JOBS) $(XDIST)
# DDS stays on this machine; every test holds a ROS domain of its own (test/conftest.py).
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export MUJOCO_GL ?= egl
export PYTHONDONTWRITEBYTECODE := 1

.PHONY: setup test test-fast test-sim test-ros demo bench lint clean

setup:
	@bash tools/setup_env.sh

# Tests that hold a real-time pace or a time limit run alone after the others: on a shared
# 2-core machine the parallel workers would take the time they measure. The second pass runs
# also when the first fails; the status is that of the first failure.
test: setup
	$(PYTEST) -m "not timing" test; status=$$?; \
	$(PYTHON) -m pytest -q -ra -m timing test && exit $$status

test-fast: setup
	$(PYTHON) -m pytest -q -ra -n $(FAST_JOBS) $(XDIST) -m unit test

test-sim: setup
	$(PYTEST) -m sim test

test-ros: setup
	$(PYTEST) -m ros test

demo: setup
	ROS_DOMAIN_ID=$${ROS_DOMAIN_ID:-42} $(PYTHON) tools/demo.py $(if $(ROBOT),--robot $(ROBOT))

bench: setup
	ROS_DOMAIN_ID=$${ROS_DOMAIN_ID:-43} $(PYTHON) bench/planner_bench.py
	$(PYTHON) bench/sim_bench.py
	ROS_DOMAIN_ID=$${ROS_DOMAIN_ID:-44} $(PYTHON) bench/ros_bench.py
	$(PYTHON) bench/envelope.py --perturbed
	$(PYTHON) bench/quadruped_bench.py
	$(PYTHON) bench/stock_robots.py
	$(PYTHON) bench/sweep_bench.py

lint: setup
	$(VENV)/bin/ruff check .

clean:
	rm -rf build out .pytest_cache
