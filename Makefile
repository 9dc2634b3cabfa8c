# Two entry points: `make run` (the default navigation benchmark) and `make test`.
# Each creates .venv and installs what is missing. torch is pinned first so that pip
# takes the local CPU build instead of pulling a multi-GB CUDA build.
PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test venv clean

$(BIN)/python:
	$(PY) -m venv $(VENV) || python3 -m venv $(VENV)

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q torch==2.13.0
	$(BIN)/pip install -q -e ".[test]"
	touch $(STAMP)

venv: $(STAMP)

run: $(STAMP)
	$(BIN)/occnav bench

test: $(STAMP)
	OMP_NUM_THREADS=2 $(BIN)/python -m pytest tests

clean:
	rm -rf $(VENV)
