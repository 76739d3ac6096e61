# Single entry point: `make demo`, `make test`, `make bench`.
# Each target builds the virtual environment from nothing if needed and installs the
# package non-editably (data files and the ament index only land that way).

PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
EXTRAS := ros,test,plot,record

# DDS stays on loopback for every process started from here (README, "DDS on loopback").
# Mirrors quatlos_ros/ros/loopback.py (test/unit/test_loopback.py checks they agree).
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export ROS_STATIC_PEERS := 127.0.0.1
export AMENT_PREFIX_PATH := $(abspath $(VENV))$(if $(AMENT_PREFIX_PATH),:$(AMENT_PREFIX_PATH))

.PHONY: venv install test test-full demo bench lint clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# Dependencies once per change of the install recipe; the package itself every time.
$(VENV)/.deps: setup.py package.xml | $(BIN)/python
	$(BIN)/python -m pip install --quiet ".[$(EXTRAS)]" "setuptools<80" colcon-common-extensions
	touch $@

venv: $(VENV)/.deps

install: venv
	$(BIN)/python -m pip install --quiet --no-deps --force-reinstall .

test: install
	ROS_PYTHON_CHECK_FIELDS=1 $(BIN)/python -m pytest test -q -p no:cacheprovider $(PYTEST_ARGS)

test-full: install
	QUATLOS_FULL=1 ROS_PYTHON_CHECK_FIELDS=1 $(BIN)/python -m pytest test -q -p no:cacheprovider $(PYTEST_ARGS)

demo: install
	$(BIN)/demo --out out

# BENCH_ARGS, e.g. "--repeat 3" (bench/results/run-1..3 and their ranges) or "--only node".
bench: install
	$(BIN)/python bench/run_all.py $(BENCH_ARGS)

# Style, the README's commands, the architecture, citations and package.xml checks.
lint: install
	$(BIN)/python -m pytest test/lint -q -p no:cacheprovider $(PYTEST_ARGS)

clean:
	rm -rf $(VENV) build install log out *.egg-info
