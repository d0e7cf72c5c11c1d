# posedyn — set-up, tests and the demonstration pipeline.
#   make demo   set up a virtual environment and run the whole chain on the shipped data
#   make test   set up the environment if needed and run the test suite (and ruff)

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
POSEDYN := $(VENV)/bin/posedyn
STAMP  := $(VENV)/.installed
BUILD  := build
PIPELINE := pipelines/layup.toml
MOLD   := datasets/mold.stl

.PHONY: demo test lint venv clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $@

test: $(STAMP)
	$(VENV)/bin/ruff check posedyn_cli tests benchmarks datasets
	$(PY) -m pytest -q

lint: $(STAMP)
	$(VENV)/bin/ruff check posedyn_cli tests benchmarks datasets

$(MOLD): datasets/make_mold.py | $(STAMP)
	$(PY) datasets/make_mold.py -o $@

demo: $(STAMP)
	@echo "pipeline stages are added as they land"

clean:
	rm -rf $(BUILD)
