# fdsc: every target bootstraps the virtual environment .venv when it is missing.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.fdsc-installed

.PHONY: run test bench clean lint

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,sweep]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/fdsc build
	$(BIN)/fdsc paper --output-dir results

test: $(STAMP)
	$(BIN)/fdsc build
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/fdsc build
	$(BIN)/python bench/run_all.py

lint: $(STAMP)
	$(BIN)/ruff check .

clean:
	rm -rf build results .pytest_cache
