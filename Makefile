# make reproduce: set up .venv and run the report's study into outputs/seed
# make test:      set up .venv and run the test suite
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# pytest-xdist workers for make test: the suite's time is mostly numba compiling
# the loops on a cold cache, one core each (0: no workers, all in one process)
TEST_WORKERS ?= 2

.PHONY: reproduce test bench validate lint clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

reproduce: $(STAMP)
	$(BIN)/toystar study seed --out outputs/seed --overwrite

test: $(STAMP)
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadgroup --durations=15

bench: $(STAMP)
	$(BIN)/toystar bench

lint: $(STAMP)
	$(BIN)/python -m pip install --quiet 'ruff>=0.5'
	$(BIN)/ruff check src tests benchmarks examples

clean:
	rm -rf $(VENV) outputs build *.egg-info src/*.egg-info
