# The commands of the README. Each creates .venv when missing and installs what it needs.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: test quick quickstart lint

# pip keeps no cache: the venv alone is about 6 GB (torch's CUDA build), and a cached copy
# of every download can fill a small CI disk.
$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --no-cache-dir --upgrade pip

$(STAMP): $(BIN)/python setup.py setup.cfg pyproject.toml
	$(BIN)/pip install --quiet --no-cache-dir torch==2.14.1 torchvision==0.29.1
	$(BIN)/pip install --quiet --no-cache-dir -e '.[dev]'
	touch $(STAMP)

# One test process per core (pytest-xdist), each with one torch thread.
test: $(STAMP)
	$(BIN)/ruff check .
	OMP_NUM_THREADS=1 $(BIN)/python -m pytest -n auto

# The suite without its slow end-to-end tests (pytest -m slow runs only those).
quick: $(STAMP)
	$(BIN)/ruff check .
	OMP_NUM_THREADS=1 $(BIN)/python -m pytest -n auto -m "not slow"

lint: $(STAMP)
	$(BIN)/ruff check .

# Maze I end to end on CPU (configs/quickstart.yaml): stores, runs and report.md in runs/quickstart.
quickstart: $(STAMP)
	$(BIN)/arp quickstart
