# octobench: `make demo` runs the main job, `make test` the test suite. Both create .venv first.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo check test test-all lint clean clean-cache

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	# torch first, pinned: a plain `torch` requirement would pull a multi-GB CUDA build.
	$(BIN)/pip install torch==2.13.0
	$(BIN)/pip install -e '.[dev]'
	touch $(STAMP)

# The benchmark on its shipped defaults: every baseline and shipped checkpoint on the static ids,
# 100 episodes each; prints the tables and writes results/<timestamp>/ (records, manifest, plots).
demo: $(STAMP)
	$(BIN)/octobench bench

# CI regression on metrics (leaderboards/reference.json).
check: $(STAMP)
	$(BIN)/octobench check

test: $(STAMP)
	$(BIN)/python -m pytest

# Everything, including the checks marked slow.
test-all: $(STAMP)
	$(BIN)/python -m pytest -m ''

lint: $(STAMP)
	$(BIN)/ruff check octobench baselines tests
	$(BIN)/lint-imports

# numba's on-disk cache does not notice edits to imported constants (octobench/sim/constants.py).
clean-cache:
	find octobench -name '__pycache__' -type d -prune -exec rm -rf {} +

clean: clean-cache
	rm -rf $(VENV)
