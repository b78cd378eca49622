# The two commands: `make demo` and `make test` (each sets the environment up first if needed).
VENV   := .venv
PYTHON := $(VENV)/bin/python
# DDS stays on this machine; each run gets its own domain (tests pick one per test).
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export MUJOCO_GL ?= egl
export PYTHONDONTWRITEBYTECODE := 1

.PHONY: setup test demo bench lint clean

setup:
	@bash tools/setup_env.sh

test: setup
	$(PYTHON) -m pytest test -q -ra

demo: setup
	ROS_DOMAIN_ID=$${ROS_DOMAIN_ID:-42} $(PYTHON) tools/demo.py $(if $(ROBOT),--robot $(ROBOT))

bench: setup
	ROS_DOMAIN_ID=$${ROS_DOMAIN_ID:-43} $(PYTHON) bench/planner_bench.py
	$(PYTHON) bench/sim_bench.py
	ROS_DOMAIN_ID=$${ROS_DOMAIN_ID:-44} $(PYTHON) bench/ros_bench.py
	$(PYTHON) bench/envelope.py --perturbed
	$(PYTHON) bench/quadruped_bench.py
	$(PYTHON) bench/sweep_bench.py

lint: setup
	$(VENV)/bin/ruff check .

clean:
	rm -rf build out .pytest_cache
