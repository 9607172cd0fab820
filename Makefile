# Everything a fresh machine needs: `make run` (set-up + main job), `make test` (set-up + all tests).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test bench lint format clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $(STAMP)

# Debian's chromium for the browser tests (Playwright drives it; it never downloads a browser).
/usr/bin/chromium:
	bash scripts/install-chromium.sh

run: $(STAMP)
	$(BIN)/vantage serve --world env_a --run

test: $(STAMP) /usr/bin/chromium
	$(BIN)/python -m pytest

bench: $(STAMP)
	$(BIN)/vantage bench --json

lint: $(STAMP)
	$(BIN)/ruff check planner server tests
	$(BIN)/ruff format --check planner server tests

format: $(STAMP)
	$(BIN)/ruff format planner server tests
	$(BIN)/ruff check --fix planner server tests

clean:
	rm -rf $(VENV) build *.egg-info
