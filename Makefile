# Quick start (README): `make demo` sets up and runs the main job, `make test` sets up and runs the tests.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
# Every wheel the project needs, fetched once: the venv installs from them, and so does
# tests/packaging/test_install.py (a fresh venv, `pip install .` offline).
WHEELS := $(VENV)/wheels

.PHONY: setup demo test test-long bench clean

$(BIN)/uavm-sitl: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip wheel --quiet --wheel-dir $(WHEELS) '.[test,view,campaign]' 'setuptools>=77'
	rm -rf build $(WHEELS)/uavm_sitl-*.whl  # the project itself installs editable
	$(BIN)/pip install --quiet --no-index --find-links $(WHEELS) -e '.[test,view,campaign]'
	$(BIN)/uavm-sitl compile  # numba's cache, so that no test or vehicle process compiles the step
	touch $@

setup: $(BIN)/uavm-sitl

demo: setup
	$(BIN)/uavm-sitl demo

# Two workers (the machine's two cores), each taking whole test files: a file's shared vehicle
# and its order stay on one worker. Simulation time keeps the tests deterministic either way.
# Chromium (the browser test of uavm-gcs view) is installed first where it is missing and we are root.
test: setup
	$(BIN)/ruff check .
	sh tools/ensure_chromium.sh
	$(BIN)/python -m pytest -q -n 2 --dist loadfile --durations=15

# The long campaigns (pytest -m long): the 100,000-frame fuzz and the one-hour soak.
test-long: setup
	$(BIN)/python -m pytest -q -m long

bench: setup
	$(BIN)/uavm-sitl bench

clean:
	rm -rf $(VENV) runs .pytest_cache build
