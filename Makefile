# Quick start (README): `make demo` sets up and runs the main job, `make test` sets up and runs the tests.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: setup demo test test-long bench clean

$(BIN)/uavm-sitl: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $@

setup: $(BIN)/uavm-sitl

demo: setup
	$(BIN)/uavm-sitl demo

test: setup
	$(BIN)/python -m pytest -q

# The long campaigns (pytest -m long): the 100,000-frame fuzz and the one-hour soak.
test-long: setup
	$(BIN)/python -m pytest -q -m long

bench: setup
	$(BIN)/uavm-sitl bench

clean:
	rm -rf $(VENV) runs .pytest_cache
