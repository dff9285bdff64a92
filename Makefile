# fdsc: every target bootstraps the virtual environment .venv when it is missing.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.fdsc-installed

.PHONY: run test test-fast bench clean lint

# setuptools' note on editable installs (a meta path finder maps ssp/ to fmu_export.ssp_sources) is silenced
$(STAMP): pyproject.toml setup.py
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	PYTHONWARNINGS='ignore:Editable installation' $(BIN)/python -m pip install --quiet -e '.[test,sweep]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/fdsc build
	$(BIN)/fdsc paper --output-dir results

# the suite on every core (pytest-xdist; a module's tests stay on one worker, so its fixtures run once)
PYTEST_XDIST ?= -n auto --dist loadscope
PYTEST_REPORT ?= --durations=25

test: $(STAMP)
	$(BIN)/fdsc build
	$(BIN)/python -m pytest -q $(PYTEST_XDIST) $(PYTEST_REPORT)

# the suite without the slow tests and those that run another tool (libcosim, a C host, valgrind...)
test-fast: $(STAMP)
	$(BIN)/python -m pytest -q $(PYTEST_XDIST) -m "not slow and not outside_tool"

bench: $(STAMP)
	$(BIN)/fdsc build
	$(BIN)/python bench/run_all.py

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

clean:
	rm -rf build results .pytest_cache .mypy_cache
