# Admissibility Atlas. `make help` lists the targets.
SHELL := /bin/bash
.DELETE_ON_ERROR:
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export MPLBACKEND := Agg
export OMP_NUM_THREADS ?= 1

.PHONY: help venv test check lint bench clean
help:  ## list the targets
	@grep -E '^[a-zA-Z_-]+:.*## ' $(MAKEFILE_LIST) | sed -E 's/:.*## /\t/' | sort

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[test]'
	touch $@

venv: $(STAMP)  ## create .venv and install the package with test extras

test: $(STAMP)  ## run the test suite
	MPLCONFIGDIR=$$(mktemp -d) $(BIN)/python -m pytest -q --mpl

lint: $(STAMP)  ## ruff lint
	$(BIN)/ruff check atlas pipelines tests

check: lint test  ## lint + tests

clean:  ## remove generated outputs (keeps outputs/README.md)
	find outputs -mindepth 1 ! -name README.md -exec rm -rf {} +
