# Everything starts from nothing: `make test` and `make demo` build the virtual environment first.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
export OMP_NUM_THREADS ?= 1
export PYTHONHASHSEED ?= 0

.PHONY: venv test lint typecheck pytest demo clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --no-compile torch==2.13.0 uv
	# uv resolves and installs the rest faster than pip (torch 2.13.0, already installed, is kept);
	# pip does it if uv cannot. Bytecode is compiled at install (uv's --compile-bytecode, then torch's
	# on 2 cores): without it every test subprocess compiles what it imports (pytest took 8 min, not 5)
	$(VENV)/bin/uv pip install --python $(PY) --quiet --compile-bytecode -e ".[dev]" || $(PY) -m pip install --quiet -e ".[dev]"
	$(PY) -m compileall -q -j 2 $(VENV)/lib/python3*/site-packages/torch > /dev/null || true
	touch $(STAMP)

lint: venv
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

typecheck: venv
	$(VENV)/bin/mypy

pytest: venv
	$(VENV)/bin/pytest -q -n 2 --maxschedchunk 1 --durations 15

test: lint typecheck pytest

demo: venv
	$(PY) -m highway_lc_hrl.demo

clean:
	rm -rf $(VENV) .mypy_cache .ruff_cache .pytest_cache
