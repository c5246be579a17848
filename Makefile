# Two commands do everything on a fresh machine (Python 3.11): `make demo` and `make test`.
# Each step leaves a stamp, so a second run reinstalls and rebuilds nothing that is in place.
SHELL := /bin/bash
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
INSTALLED := $(VENV)/.installed
WS := ros2_ws
BUILT := $(WS)/install/.built
SOURCES := $(shell find src config -type f \( -name '*.py' -o -name '*.xml' -o -name '*.cfg' -o -name '*.yaml' \) -not -path '*/__pycache__/*')
SCENARIO ?= config/scenarios/paper_mu0.yaml
SWEEP_ARGS ?=
PYTEST_ARGS ?=

.PHONY: setup build demo sweep test test-slow fuzz lint bench validate docs clean

setup: $(BUILT)

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(INSTALLED): requirements.txt constraints.txt | $(BIN)/python
	$(BIN)/python -m pip install --disable-pip-version-check -q -r requirements.txt -c constraints.txt
	touch $@

$(BUILT): $(INSTALLED) $(SOURCES)
	cd $(WS) && ../$(BIN)/colcon build --event-handlers console_direct- summary-
	touch $@

build: $(BUILT)

# `ros2 run mpc3_bringup scenario ...` without the ros2 CLI: the installed executable, workspace sourced.
RUN := source $(WS)/install/setup.bash && $(WS)/install/mpc3_bringup/lib/mpc3_bringup

demo: $(BUILT)
	$(RUN)/scenario $(SCENARIO)

sweep: $(BUILT)
	$(RUN)/sweep $(SWEEP_ARGS)

lint: $(INSTALLED)
	$(BIN)/ruff check .

test: $(BUILT) lint
	source $(WS)/install/setup.bash && $(BIN)/python -m pytest $(PYTEST_ARGS)

test-slow: $(BUILT)
	source $(WS)/install/setup.bash && $(BIN)/python -m pytest -m slow --run-slow $(PYTEST_ARGS)

# Property tests with fresh random examples, many more of them than `make test` draws (always the same ones).
fuzz: $(INSTALLED)
	HYPOTHESIS_PROFILE=explore $(BIN)/python -m pytest -p no:cacheprovider $(PYTEST_ARGS) \
		$$(grep -l '^from hypothesis' src/*/test/test_*.py tests/integration/test_*.py)

# Every benchmark in turn, then their lines that name a target, together (bench/last_run.log holds all output).
bench: $(BUILT)
	source $(WS)/install/setup.bash && set -o pipefail && for b in bench/bench_*.py; do echo "== $$b"; \
		$(BIN)/python $$b || exit 1; done 2>&1 | tee bench/last_run.log
	@echo "== the targets, as measured in this run"; grep -E "^== |target|slope|peak RSS" bench/last_run.log

# The validation matrix (bench/validation_matrix.py): every case and ensemble member, per track and section; writes
# docs/validation.md. About 20 minutes on 2 cores.
validate: $(BUILT)
	source $(WS)/install/setup.bash && $(BIN)/python bench/validation_matrix.py

# config/params/*.yaml and docs/ros_api.md, generated from the parameter specs and mpc3_common.interfaces.
docs: $(BUILT)
	source $(WS)/install/setup.bash && $(BIN)/python -m mpc3_bringup.api_docs

clean:
	rm -rf $(WS)/build $(WS)/install $(WS)/log
