# isl_ros: the two commands a newcomer needs.
#   make demo   set up .venv (if missing) and run the main job
#   make test   set up .venv (if missing) and run the whole suite
SHELL := /bin/bash
PY ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# Keep DDS discovery on this machine (no traffic beyond loopback).
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
DEMO_OUT ?= runs/demo
# the documented 2r_6x3 budget (isl_ros/defaults.py BUDGET; EXPERIMENTS 4.3: holds up to 1.5x it)
DEMO_SAMPLES ?= 15000

.PHONY: demo test venv bench clean

venv: $(STAMP)

$(STAMP): requirements.txt isl_ros/setup.py isl_ros/package.xml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --disable-pip-version-check -r requirements.txt
	$(BIN)/python -m pip install -q --disable-pip-version-check --no-deps -e isl_ros
	touch $(STAMP)

demo: $(STAMP)
	source $(BIN)/activate && ros2 run isl_ros learn --robot 2r --out $(DEMO_OUT) --max-samples $(DEMO_SAMPLES)

test: $(STAMP)
	source $(BIN)/activate && python -m pytest -q tests

bench: $(STAMP)
	source $(BIN)/activate && python bench/run_all.py

clean:
	rm -rf $(VENV) build install log runs
