# Quick start: `make demo` and `make test` each build their own virtual environment.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
DEMO_OUT ?= runs/demo

.PHONY: demo test venv bench clean

$(BIN)/activate: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e ".[test]"
	touch $(BIN)/activate

venv: $(BIN)/activate

demo: venv
	rm -rf $(DEMO_OUT)
	$(BIN)/platoonlab run lpf-trapezoid --out $(DEMO_OUT)
	@echo "report: $(DEMO_OUT)/report.html"

test: venv
	$(BIN)/python -m pytest -n 2 --durations=15

bench: venv
	$(BIN)/python benchmarks/throughput.py

clean:
	rm -rf $(VENV) runs build *.egg-info src/*.egg-info
