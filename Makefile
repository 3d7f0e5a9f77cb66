# nxtlab: `make run` starts the demo, `make test` runs the whole suite. Both set up what they need.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
RUN_STAMP  := $(VENV)/.run-installed
TEST_STAMP := $(VENV)/.test-installed

.PHONY: run test lint typecheck pytest bench bench-scale install clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

$(RUN_STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e '.[postgres]'
	touch $@

$(TEST_STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e '.[dev,postgres]'
	touch $@ $(RUN_STAMP)

install: $(RUN_STAMP)

## The demo: SQLite under var/, migrations, demo course, server on :8000, 15 simulated stations.
run: $(RUN_STAMP)
	$(BIN)/nxtlab demo

## Lint, types and the whole pytest suite (browser tests included), on every core.
test: $(TEST_STAMP) lint typecheck pytest

lint: $(TEST_STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

typecheck: $(TEST_STAMP)
	$(BIN)/mypy app hardware tests

# pytest-xdist: one worker per core (each with its own databases and ports); the 20 slowest
# tests are listed before the summary. PYTEST_WORKERS=0 runs everything in one process.
PYTEST_WORKERS ?= logical
pytest: $(TEST_STAMP)
	$(BIN)/pytest -n $(PYTEST_WORKERS) --dist worksteal --durations=20

bench: $(TEST_STAMP)
	$(BIN)/python bench/fanout.py

## nginx in front of 3 server processes on PostgreSQL and Redis (bench/README.md: what it needs).
bench-scale: $(TEST_STAMP)
	$(BIN)/python bench/scale.py --processes 3 --stations 15 --viewers 150

clean:
	rm -rf $(VENV) .mypy_cache .ruff_cache .pytest_cache
