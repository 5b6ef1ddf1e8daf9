# Set-up and entry points. `make demo` and `make test` work on a fresh machine: they create
# .venv at the repository root, install the CPU torch wheel first (so no CUDA build is
# pulled), then the package.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
TORCH_SPEC ?= torch==2.13.0

.PHONY: demo test lint bench clean

$(VENV)/.base: pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet "$(TORCH_SPEC)"
	$(PY) -m pip install --quiet -e ".[sim,plot]"
	touch $@

$(VENV)/.dev: $(VENV)/.base
	$(PY) -m pip install --quiet -e ".[dev]"
	touch $@

# The tokenizer demo (seconds), then the whole loop: demonstrations, BEAST-ACT, evaluation.
demo: $(VENV)/.base
	$(VENV)/bin/beast demo --out outputs/demo --overwrite
	$(VENV)/bin/beast pipeline --out outputs/pipeline

test: $(VENV)/.dev
	$(PY) -m ruff check src tests benchmarks
	$(PY) -m pytest

lint: $(VENV)/.dev
	$(PY) -m ruff check src tests benchmarks
	$(PY) -m ruff format --check src tests benchmarks

bench: $(VENV)/.base
	$(PY) benchmarks/tokenizer_speed.py

clean:
	rm -rf $(VENV) outputs .pytest_cache .hypothesis
