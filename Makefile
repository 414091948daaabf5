# Primer: `make help` lists the targets.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.primer-installed

.DEFAULT_GOAL := help
.PHONY: help setup run test check lint typecheck bench test-slow clean

help: ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk 'BEGIN {FS = ":.*## "} {printf "  make %-10s %s\n", $$1, $$2}'

SETUP_LOG := $(VENV)/setup.log
EXTRAS := .[dev,ray]
# One line a step on screen; pip's own output goes to $(SETUP_LOG), shown only if a step fails.
step = echo "setup: $(1)"; $(2) >> $(SETUP_LOG) 2>&1 || { \
	echo "setup failed while $(1); the end of $(SETUP_LOG):"; tail -n 25 $(SETUP_LOG); exit 1; }

$(STAMP): pyproject.toml constraints.txt
	@test -x $(BIN)/python || { echo "setup: creating $(VENV) (pip's output goes to $(SETUP_LOG))"; $(PYTHON) -m venv $(VENV); }
	@: > $(SETUP_LOG)
	@$(call step,upgrading pip,$(BIN)/python -m pip install --upgrade pip)
	@# torch first: this exact pin takes the CPU build; a looser spec can pull a CUDA build.
	@$(call step,installing torch 2.13.0 (the CPU build),$(BIN)/python -m pip install torch==2.13.0)
	@$(call step,installing Primer and its tools,$(BIN)/python -m pip install -c constraints.txt -e '$(EXTRAS)')
	@touch $(STAMP)
	@echo "setup: done"

setup: $(STAMP) ## create .venv and install Primer with its dev tools (quick when done)

run: setup ## start the TUI on the default workspace (created on first use)
	$(BIN)/primer tui

# Tests run in parallel, one worker a core (most of them wait on job processes and previews).
TEST_WORKERS ?= auto

test: setup lint typecheck ## ruff and strict mypy, then the test suite (the slow ones excluded) on TEST_WORKERS workers
	$(BIN)/python -m pytest -n $(TEST_WORKERS) --dist loadgroup

test-slow: setup ## run only the slow tests: statistical checks and the longest end-to-end runs
	$(BIN)/python -m pytest -m slow

lint: setup ## ruff
	$(BIN)/ruff check core tui tests bench
	$(BIN)/ruff format --check core tui tests bench

typecheck: setup ## mypy
	$(BIN)/mypy

check: test ## the same as make test

BENCH_WS ?= data/bench-workspace

bench: setup ## run the benchmarks; each prints its figures and a ratio
	@for b in replay label_latency ui_under_training reward_throughput active_labelling; do \
		echo "== bench/bench_$$b.py"; $(BIN)/python bench/bench_$$b.py || exit 1; done
	@echo "== bench/bench_primitives.py ($(BENCH_WS))"
	@if [ -d $(BENCH_WS) ]; then echo "reusing $(BENCH_WS) (remove it to rebuild)"; \
		else $(BIN)/python bench/bench_primitives.py --workspace $(BENCH_WS) || exit 1; fi
	@echo "== bench/bench_preview_latency.py"
	@$(BIN)/python bench/bench_preview_latency.py --workspace $(BENCH_WS)
	@echo "== bench/bench_scripted_demo.py"
	@$(BIN)/python bench/bench_scripted_demo.py --workspace $(BENCH_WS)

clean: ## remove caches (keeps .venv and workspaces)
	rm -rf .pytest_cache .mypy_cache .ruff_cache
