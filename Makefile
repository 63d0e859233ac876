# Quick start: `make demo` and `make test` each build their own virtual environment.
# The demo installs the core and the [report] extra (interactive figures); the tests also
# install their extras (SUMO 1.28 included).
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
DEMO_OUT ?= runs/demo
# The installer: uv (from PyPI, put into the venv by its stock pip) resolves and installs
# the wheels in parallel: a fresh clone's install takes 3-5x less time than with pip
# (benchmarks/README.md, `make demo`). pip takes over when uv cannot be installed or fails
# (an index only pip.conf knows, no network to PyPI); INSTALLER=pip forces pip.
INSTALLER ?= uv
PIP := $(BIN)/pip --disable-pip-version-check
# Bytecode: Python writes it at the first import of each module, into this venv and the
# checkout's (git-ignored) __pycache__. Where the environment forbids that
# (PYTHONDONTWRITEBYTECODE), every run would compile its ~1900 modules again (+2.6 s), so
# the commands below allow it for themselves: only what they import is compiled, once,
# instead of the whole environment at install (uv --compile-bytecode: +10-25 s here).
WRITE_BYTECODE := PYTHONDONTWRITEBYTECODE=

# One line of shell: `$(call install,ARGS)` installs ARGS with uv, else with pip.
install = if [ "$(INSTALLER)" = uv ] && [ -x $(BIN)/uv ] && $(BIN)/uv pip install --quiet --python $(BIN)/python $(1); then :; \
	else $(PIP) install --quiet $(1); fi

.PHONY: demo test venv bench clean

# The venv is made without pip, then uv is installed into it by the interpreter's own pip
# (`pip --python`, pip >= 22.3) and uv installs the venv's pip (for the `.venv/bin/python -m
# pip` commands the docs and messages give): ensurepip alone took 4.4 s of CPU, a fifth of a
# fresh clone's `make demo` (benchmarks/README.md). Where that fails (no pip beside the
# interpreter, an old one, INSTALLER=pip), ensurepip makes the venv's pip as before.
$(VENV)/.base:
	$(PYTHON) -m venv --without-pip $(VENV)
	if [ "$(INSTALLER)" = uv ] && $(PYTHON) -m pip --python $(BIN)/python install --quiet --disable-pip-version-check uv 2>/dev/null \
		&& $(BIN)/uv pip install --quiet --python $(BIN)/python pip; then :; \
	else $(BIN)/python -m ensurepip --default-pip >/dev/null \
		&& { [ "$(INSTALLER)" != uv ] || $(PIP) install --quiet uv || echo "note: uv not installed: pip installs" >&2; }; fi
	touch $@

$(VENV)/.core: $(VENV)/.base pyproject.toml
	$(call install,-e .)
	touch $@

# One installer call for the core and the extra: the editable build and the resolution run once.
$(VENV)/.report: $(VENV)/.base pyproject.toml
	$(call install,-e ".[report]")
	touch $@

# The tests also install the example components of examples/ (docs/extending.md): they are
# found, as any third party's, through their entry points.
$(VENV)/.test: $(VENV)/.base pyproject.toml examples/platoonlab-examples/pyproject.toml
	$(call install,-e ".[test]" -e examples/platoonlab-examples)
	touch $@

venv: $(VENV)/.core

demo: $(VENV)/.report
	rm -rf $(DEMO_OUT)
	$(WRITE_BYTECODE) $(BIN)/platoonlab run lpf-trapezoid --out $(DEMO_OUT)
	@echo "report: $(DEMO_OUT)/report.html"

# Three workers on two cores: a fifth of the suite waits on wall-clock time (deployed runs
# on real sockets, SUMO servers, subprocesses), and a third worker fills those waits. The
# kernels are compiled first, by two processes (tests/warm_kernels.py): the workers would
# otherwise compile the same ones at once.
test: $(VENV)/.test
	$(WRITE_BYTECODE) $(BIN)/python tests/warm_kernels.py
	$(WRITE_BYTECODE) $(BIN)/python -m pytest -n 3 --durations=15

bench: $(VENV)/.test
	$(WRITE_BYTECODE) $(BIN)/python benchmarks/throughput.py
	$(WRITE_BYTECODE) $(BIN)/python benchmarks/plexe_vs_sumo.py

clean:
	rm -rf $(VENV) runs build *.egg-info src/*.egg-info
