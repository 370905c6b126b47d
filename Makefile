# franka_robot_controller_pi: setup, demo, tests, benchmarks and experiments.
# `make demo` and `make test` work on a fresh Debian 12 machine as root.
SHELL := /bin/bash
ROOT  := $(abspath $(dir $(lastword $(MAKEFILE_LIST))))
VENV  := $(ROOT)/.venv
WS    := $(ROOT)/.ws
PY    := $(VENV)/bin/python
PKG   := franka_robot_controller_pi

.PHONY: all setup deps venv build demo demo-gripper test unit rostest lint bench flood soak hogs experiments probe cluster-deps test-cluster mutation mutation-tools clean help

all: setup

help:
	@echo "make demo         install everything, run the trapezoid controller demo on the simulator"
	@echo "make demo-gripper pick and place the 5 cm cube with the simulated Franka Hand (plot + images)"
	@echo "make test         install everything, run lint, unit tests and rostests"
	@echo "make setup        install Debian packages, the venv and build the catkin workspace"
	@echo "make bench        write docs/BENCHMARKS.md and docs/FLOOD.md (make flood: only the latter)"
	@echo "make soak         1 h of simulated time with random commands and faults; writes docs/SOAK.md"
	@echo "make hogs         the paper's launch 10 min idle + 10 min moving beside 2 CPU hogs; writes docs/HOGS.md"
	@echo "make experiments  reproduce the paper's experiments into docs/experiments/"
	@echo "make probe        probe soft materials with the arm, identify them: docs/probing/"
	@echo "make cluster-deps install dask.distributed for probe_material --scheduler ADDRESS"
	@echo "make mutation     mutation testing of the core modules into docs/MUTATION.md (slow; not in make test)"
	@echo "                  one or some modules: make mutation MODULE=fci  (MODULE=\"fci motion\"; MUTATION_JOBS=2)"
	@echo "                  go on with a stopped run: make mutation MODULE=motion MUTATION_ARGS=--resume"
	@echo "make clean        remove the venv and the workspace"

setup: build

deps: $(WS)/.deps-stamp
$(WS)/.deps-stamp: tools/debian-packages.txt tools/install-debian-deps.sh
	tools/install-debian-deps.sh
	mkdir -p $(WS) && touch $@

venv: $(VENV)/.pip-stamp
$(VENV)/.pip-stamp: requirements.txt $(WS)/.deps-stamp
	test -x $(PY) || /usr/bin/python3 -m venv --system-site-packages $(VENV)
	$(PY) -m pip install -q --disable-pip-version-check -r requirements.txt
	touch $@

build: $(WS)/.build-stamp
$(WS)/.build-stamp: $(VENV)/.pip-stamp CMakeLists.txt package.xml setup.py \
		$(wildcard msg/*.msg srv/*.srv scripts/* cfg/*.cfg) \
		$(shell find standard_packages examples -type f 2>/dev/null)
	@# The workspace: this package as a folder of links to the repository's entries, the standard
	@# packages the ROS environment lacks, the example packages (tools/link-workspace.sh says why).
	tools/link-workspace.sh $(WS)/src
	@# Generated message modules are rebuilt every time: a type this package no longer defines
	@# (now from a standard package) must not linger in the devel space.
	rm -rf $(WS)/devel/lib/python3/dist-packages/$(PKG)/msg $(WS)/devel/lib/python3/dist-packages/$(PKG)/srv
	cd $(WS) && source $(VENV)/bin/activate && \
	  catkin_make --force-cmake -DPYTHON_EXECUTABLE=$(PY) -DCATKIN_ENABLE_TESTING=ON \
	    -DCMAKE_BUILD_TYPE=Release > $(WS)/build.log 2>&1 \
	  || { tail -40 $(WS)/build.log; echo "catkin_make failed; full log: $(WS)/build.log"; exit 1; }
	@# The compiled 1 kHz kernels into numba's cache (a fresh checkout's first node would compile for ~6 s).
	./env.sh $(PY) tools/warm-kernels.py
	touch $@

demo: build
	./env.sh $(PY) -m $(PKG).evaluation.demo --out $(ROOT)/out/demo

demo-gripper: build
	./env.sh $(PY) -m $(PKG).evaluation.pick_place --out $(ROOT)/out/demo_gripper

test: build
	./env.sh tools/run_tests.sh

unit: build
	./env.sh tools/run_tests.sh --unit-only

lint: build
	./env.sh ruff check src scripts test tools

bench: build
	./env.sh $(PY) -m $(PKG).evaluation.bench --out $(ROOT)/docs/BENCHMARKS.md
	./env.sh $(PY) -m $(PKG).evaluation.flood --out $(ROOT)/docs/FLOOD.md

flood: build
	./env.sh $(PY) -m $(PKG).evaluation.flood --out $(ROOT)/docs/FLOOD.md

soak: build
	./env.sh $(PY) -m $(PKG).evaluation.soak --minutes 60 --out $(ROOT)/docs/SOAK.md

hogs: build
	./env.sh $(PY) -m $(PKG).evaluation.hogs --out $(ROOT)/docs/HOGS.md

experiments: build
	./env.sh $(PY) -m $(PKG).evaluation.experiments --out $(ROOT)/docs/experiments

probe: build
	./env.sh $(PY) -m $(PKG).probing.campaign --out $(ROOT)/docs/probing $(PROBE_ARGS)

cluster-deps: venv
	$(PY) -m pip install -q --disable-pip-version-check -r requirements-cluster.txt

test-cluster: build cluster-deps
	./env.sh $(PY) -m pytest -q -p no:cacheprovider test/cluster

# Mutation testing (tools/mutation.py): mutmut, pinned in requirements-dev.txt, is installed into
# .ws/mutation-tools (on PYTHONPATH for this target only), not into the venv that `make test` uses.
MODULE ?=
MUTATION_JOBS ?= 2
MUTATION_ARGS ?=
MUTATION_TOOLS := $(WS)/mutation-tools

mutation-tools: $(MUTATION_TOOLS)/.stamp
$(MUTATION_TOOLS)/.stamp: requirements-dev.txt $(VENV)/.pip-stamp
	rm -rf $(MUTATION_TOOLS)
	$(PY) -m pip install -q --disable-pip-version-check --no-deps --target $(MUTATION_TOOLS) -r requirements-dev.txt
	touch $@

mutation: build mutation-tools
	PYTHONPATH=$(MUTATION_TOOLS)$${PYTHONPATH:+:$$PYTHONPATH} \
	  ./env.sh nice -n 15 $(PY) tools/mutation.py --jobs $(MUTATION_JOBS) $(MUTATION_ARGS) $(MODULE)

clean:
	rm -rf $(VENV) $(WS)
