# octobench: `make demo` runs the main job, `make test` the test suite. Both create .venv first,
# from the lock (requirements.lock): the exact versions behind the committed leaderboards.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
LOCK := requirements.lock
# torch first, pinned: a plain `torch` requirement would pull a multi-GB CUDA build. The lock's
# torch==2.13.0+cpu is then already satisfied.
TORCH := torch==2.13.0
PIP_TOOLS := pip-tools==7.7.0
LOCK_VENV := .venv-lock
LATEST_VENV ?= /tmp/octobench-latest

.PHONY: demo check test test-all test-latest lock lint docs clean clean-cache

$(STAMP): pyproject.toml $(LOCK)
	rm -rf $(VENV)
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install $(TORCH)
	$(BIN)/pip install -r $(LOCK)
	# The project itself, with the lock's setuptools and nothing resolved anew.
	$(BIN)/pip install --no-deps --no-build-isolation -e .
	touch $(STAMP)

# The benchmark on its shipped defaults: every baseline and shipped checkpoint on the static ids,
# 100 episodes each; prints the tables and writes results/<timestamp>/ (records, manifest, plots).
demo: $(STAMP)
	$(BIN)/octobench bench

# CI regression on metrics (leaderboards/reference.json, every metric exact), then the same
# commands from a wheel install in a temporary directory (tests/cli/test_wheel.py, about 1 minute),
# then every kind of record under forced CPU code paths (tests/test_portability.py, about 4 minutes).
check: $(STAMP)
	$(BIN)/octobench check
	$(BIN)/python -m pytest -q -m slow tests/cli/test_wheel.py
	$(BIN)/python -m pytest -q -m portability tests/test_portability.py

test: $(STAMP)
	$(BIN)/python -m pytest

# Everything, including the checks marked slow.
test-all: $(STAMP)
	$(BIN)/python -m pytest -m ''

# Regenerate the lock from pyproject's ranges (runtime, dev, interop, ray and benchmarl extras), keeping the
# locked versions that still satisfy them (`make lock UPGRADE=1`: the newest of everything). Then
# rerun `make test` and `make check`, and commit the lock with the change.
UPGRADE ?=
lock:
	$(PYTHON) -m venv $(LOCK_VENV)
	$(LOCK_VENV)/bin/pip install -q $(PIP_TOOLS)
	$(LOCK_VENV)/bin/pip-compile $(if $(UPGRADE),--upgrade) --allow-unsafe --extra dev --extra interop \
		--extra ray --extra benchmarl --strip-extras --no-emit-index-url --no-emit-find-links -o $(LOCK) pyproject.toml

# Early warning: the suite in a throwaway venv with the newest releases pyproject allows (torch held
# at 2.13.0, see above). Run it before `make lock` and when a dependency publishes a new release.
test-latest:
	rm -rf $(LATEST_VENV)
	$(PYTHON) -m venv $(LATEST_VENV)
	$(LATEST_VENV)/bin/pip install $(TORCH)
	$(LATEST_VENV)/bin/pip install -e '.[dev,interop]'
	$(LATEST_VENV)/bin/pip freeze > $(LATEST_VENV)/freeze.txt
	$(LATEST_VENV)/bin/python -m pytest

# The docs site (mkdocs.yml) into build/site, in strict mode: a broken link, anchor or page fails.
# The env id pages and the leaderboard pages are generated at build time (docs/hooks.py).
# Material for MkDocs prints a notice about its successor unless told not to.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict

lint: $(STAMP)
	$(BIN)/ruff check octobench baselines tests docs
	$(BIN)/lint-imports

# numba's on-disk cache does not notice edits to imported constants (octobench/sim/constants.py).
clean-cache:
	find octobench -name '__pycache__' -type d -prune -exec rm -rf {} +

clean: clean-cache
	rm -rf $(VENV) $(LOCK_VENV)
