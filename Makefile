# Single entry point: `make demo`, `make test`, `make bench`, `make mutation` (and
# `make mutation-ros` for the ROS edge).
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

.PHONY: mutation-sample venv install test test-full demo bench lint mutation mutation-ros clean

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

# Mutation testing of the ROS-free core (docs/mutation-testing.md). Its own venv holds the
# dependencies only, never the package, so the tests can import nothing but mutmut's mutated
# copy (out/mutation/mutants). Reports: out/mutation/report.md and report.json.
# Incremental: mutmut keeps its verdicts in out/mutation/mutants and runs only the mutants
# without one (new, in a changed function, or reached by a changed test); an interrupted run
# resumes. MUTATION_FRESH=1 starts from a clean copy. One module, all its mutants again:
# `make mutation MODULES=quatlos_ros/guidance/path.py` (several: space-separated).
# MUTATION_JOBS workers.
MVENV         ?= .venv-mutation
MBIN          := $(MVENV)/bin
MUTATION_DEPS := mutmut==3.10.* numpy scipy hypothesis pytest pytest-timeout pyyaml matplotlib
MUTATION_JOBS ?= 1
MODULES       ?=
MUTATION_FRESH ?=
MUTANT_GLOBS  := $(if $(MODULES),$(foreach m,$(MODULES),'$(subst /,.,$(m:.py=)).*'))

$(MVENV)/.deps: Makefile
	$(PYTHON) -m venv $(MVENV)
	$(MBIN)/python -m pip install --quiet --upgrade pip
	$(MBIN)/python -m pip install --quiet $(foreach d,$(MUTATION_DEPS),"$(d)")
	touch $@

mutation: $(MVENV)/.deps
	@if $(MBIN)/python -m pip show --quiet quatlos_ros 2>/dev/null; then \
	  echo "$(MVENV) has quatlos_ros installed: the tests would not see the mutants"; exit 1; fi
	$(if $(MUTATION_FRESH),rm -rf out/mutation/mutants)
	@mkdir -p out/mutation
	@echo "mutmut: $(or $(MUTANT_GLOBS),every mutant without a verdict), $(MUTATION_JOBS)" \
	  "worker(s); log in out/mutation/mutmut.log"
	@start=$$(date +%s); \
	nice -n 19 $(MBIN)/mutmut run --max-children $(MUTATION_JOBS) $(MUTANT_GLOBS) \
	  > out/mutation/mutmut.log 2>&1 || { tail -c 3000 out/mutation/mutmut.log; exit 1; }; \
	$(MBIN)/python mutation/report.py --wall-time $$(( $$(date +%s) - start )) \
	  $(if $(MODULES),--modules $(MODULES))

# Mutation testing of the ROS edge (docs/mutation-testing.md, "Outside the core"): the
# files ROS_MUTATE names against the tests ROS_MUTATION_TESTS names, in a copy of the tree
# (out/mutation-ros: the working tree's files, tracked or new, copied afresh each time;
# only the copy's out/, its log and its selection record are kept) whose [mutmut] section
# mutation/ros_config.py rewrites, with a venv of its own that has rclpy and the test extra
# but not the package. Incremental like `make mutation` (the copy keeps its verdicts).
# Report: out/mutation-ros/out/mutation/report.md. MUTATION_JOBS workers.
RVENV              ?= .venv-mutation-ros
RBIN               := $(abspath $(RVENV))/bin
ROS_MUTATE         ?= quatlos_ros/ros/wire.py quatlos_ros/ros/conversions.py
ROS_MUTATION_TESTS ?= test/node/test_wire.py test/node/test_conversions.py

$(RVENV)/.deps: setup.py package.xml Makefile
	$(PYTHON) -m venv $(RVENV)
	$(RBIN)/python -m pip install --quiet --upgrade pip
	$(RBIN)/python -m pip install --quiet ".[ros,test]" "mutmut==3.10.*" "setuptools<80"
	$(RBIN)/python -m pip uninstall --quiet --yes quatlos_ros
	touch $@

mutation-ros: $(RVENV)/.deps
	@if $(RBIN)/python -m pip show --quiet quatlos_ros 2>/dev/null; then \
	  echo "$(RVENV) has quatlos_ros installed: the tests would not see the mutants"; exit 1; fi
	@mkdir -p out/mutation-ros
	find out/mutation-ros -mindepth 1 -maxdepth 1 ! -name out ! -name mutmut.log \
	  ! -name .mutation-ros-selection -exec rm -rf {} +
	git ls-files -z --cached --others --exclude-standard \
	  | tar --null --ignore-failed-read -T - -cf - | tar -xf - -C out/mutation-ros
	$(RBIN)/python mutation/ros_config.py out/mutation-ros/setup.cfg \
	  --mutate $(ROS_MUTATE) --tests $(ROS_MUTATION_TESTS)
	@echo "mutmut: $(ROS_MUTATE), $(MUTATION_JOBS) worker(s); log in out/mutation-ros/mutmut.log"
	@cd out/mutation-ros && start=$$(date +%s); \
	AMENT_PREFIX_PATH=$(abspath $(RVENV)) nice -n 19 $(RBIN)/mutmut run \
	  --max-children $(MUTATION_JOBS) > mutmut.log 2>&1 || { tail -c 3000 mutmut.log; exit 1; }; \
	$(RBIN)/python mutation/report.py --wall-time $$(( $$(date +%s) - start )) \
	  --modules $(ROS_MUTATE)

# A seeded random sample of the mutants without a verdict, run and turned into an estimate
# of each package's score with its 95 % interval (mutation/sample.py): minutes, not the
# hours of the rest. Needs the copy a `make mutation` made (it may have been stopped).
MUTATION_SAMPLE ?= 150
MUTATION_SEED   ?= 1
mutation-sample: $(MVENV)/.deps
	@test -d out/mutation/mutants || { echo "no out/mutation/mutants: run make mutation" \
	  "first (stopping it once it runs mutants is fine)"; exit 1; }
	$(MBIN)/python mutation/sample.py draw --per-package $(MUTATION_SAMPLE) \
	  --seed $(MUTATION_SEED)
	nice -n 19 $(MBIN)/mutmut run --max-children $(MUTATION_JOBS) \
	  $$(cat out/mutation/sample.txt) > out/mutation/mutmut-sample.log 2>&1 \
	  || { tail -c 3000 out/mutation/mutmut-sample.log; exit 1; }
	$(MBIN)/python mutation/sample.py estimate

clean:
	rm -rf $(VENV) $(MVENV) $(RVENV) build install log out *.egg-info
