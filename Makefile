# Primer: `make help` lists the targets.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.primer-installed

.DEFAULT_GOAL := help
.PHONY: help setup run test check lint typecheck bench test-slow clean

help: ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk 'BEGIN {FS = ":.*## "} {printf "  make %-10s %s\n", $$1, $$2}'

$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	# torch first: this exact pin takes the CPU build; a looser spec can pull a CUDA build.
	$(BIN)/python -m pip install --quiet torch==2.13.0
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[dev]'
	touch $(STAMP)

setup: $(STAMP) ## create .venv and install Primer with its dev tools (quick when done)

run: setup ## start the TUI on the default workspace (created on first use)
	$(BIN)/primer tui

test: setup ## run the test suite (slow statistical tests excluded)
	$(BIN)/python -m pytest

test-slow: setup ## run only the slow statistical tests
	$(BIN)/python -m pytest -m slow

lint: setup ## ruff
	$(BIN)/ruff check core tui tests bench
	$(BIN)/ruff format --check core tui tests bench

typecheck: setup ## mypy
	$(BIN)/mypy

check: lint typecheck test ## ruff, mypy and the tests

bench: setup ## run the benchmarks; each prints its figures and a ratio
	@for b in bench/bench_*.py; do echo "== $$b"; $(BIN)/python $$b || exit 1; done

clean: ## remove caches (keeps .venv and workspaces)
	rm -rf .pytest_cache .mypy_cache .ruff_cache
