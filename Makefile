# One Makefile for the whole project. `make run` and `make test` bootstrap .venv on a fresh machine.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export HILS_NUMBA_CACHE ?= $(CURDIR)/.cache/numba

.PHONY: run test bench lint venv clean

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	@touch $(STAMP)

venv: $(STAMP)

run: $(STAMP)
	$(BIN)/hils simulate excavator-20t digging-90deg --dt 0.001 --out data/demo-digging.parquet

test: $(STAMP)
	$(BIN)/python -m pytest -n 2 --dist loadfile tests --ignore=tests/benchmarks

bench: $(STAMP)
	$(BIN)/python -m tests.benchmarks.run_all

lint: $(STAMP)
	$(BIN)/ruff check backend tests
	$(BIN)/ruff format --check backend tests
	$(BIN)/mypy backend/hils/physics

clean:
	rm -rf $(VENV) .cache .pytest_cache
