# Quick start: `make demo` and `make test` each build their own virtual environment.
# The demo installs the core and the [report] extra (interactive figures); the tests also
# install their extras (SUMO 1.28 included).
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
DEMO_OUT ?= runs/demo

.PHONY: demo test venv bench clean

$(VENV)/.core: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e .
	touch $@

$(VENV)/.report: $(VENV)/.core pyproject.toml
	$(BIN)/pip install --quiet -e ".[report]"
	touch $@

$(VENV)/.test: $(VENV)/.core pyproject.toml
	$(BIN)/pip install --quiet -e ".[test]"
	touch $@

venv: $(VENV)/.core

demo: $(VENV)/.report
	rm -rf $(DEMO_OUT)
	$(BIN)/platoonlab run lpf-trapezoid --out $(DEMO_OUT)
	@echo "report: $(DEMO_OUT)/report.html"

test: $(VENV)/.test
	$(BIN)/python -m pytest -n 2 --durations=15

bench: $(VENV)/.test
	$(BIN)/python benchmarks/throughput.py
	$(BIN)/python benchmarks/plexe_vs_sumo.py

clean:
	rm -rf $(VENV) runs build *.egg-info src/*.egg-info
