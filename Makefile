# Set-up and entry points. `make demo` and `make test` work on a fresh machine: they create
# .venv at the repository root, install the CPU torch wheel first (so no CUDA build is
# pulled), then the package.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
TORCH_SPEC ?= torch==2.13.0

LEROBOT_VENV := .venv-lerobot

.PHONY: demo test test-lerobot lint bench clean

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
	$(PY) -m ruff check src tests benchmarks plugins
	$(PY) -m pytest

# Against the real LeRobot 0.4.4 in an environment of its own (it pins torch < 2.11: pip takes a CUDA
# torch 2.10 build, about 4 minutes and 8.6 GB); its video decoding needs FFmpeg's shared libraries.
# Not part of `make test` (CI): run it before every change to the LeRobot code (docs/lerobot.md).
$(LEROBOT_VENV)/.ok: pyproject.toml plugins/lerobot/pyproject.toml
	@ldconfig -p | grep -q libavcodec || { echo "test-lerobot needs FFmpeg's shared libraries: apt-get install ffmpeg"; exit 1; }
	test -x $(LEROBOT_VENV)/bin/python || $(PYTHON) -m venv $(LEROBOT_VENV)
	$(LEROBOT_VENV)/bin/pip install --quiet "lerobot==0.4.4" "gym-aloha>=0.1.2,<0.2" pytest pytest-timeout
	# BEAST-F's Florence-2; transformers < 4.58 keeps LeRobot's huggingface-hub < 0.36
	$(LEROBOT_VENV)/bin/pip install --quiet "transformers>=4.50,<4.58" pillow "huggingface-hub>=0.34.2,<0.36"
	$(LEROBOT_VENV)/bin/pip install --quiet -e . -e plugins/lerobot
	touch $@

test-lerobot: $(LEROBOT_VENV)/.ok
	MUJOCO_GL=egl $(LEROBOT_VENV)/bin/python -m pytest -q -p no:cacheprovider plugins/lerobot/tests

lint: $(VENV)/.dev
	$(PY) -m ruff check src tests benchmarks plugins
	$(PY) -m ruff format --check src tests benchmarks plugins

bench: $(VENV)/.base
	$(PY) benchmarks/tokenizer_speed.py

clean:
	rm -rf $(VENV) $(LEROBOT_VENV) outputs .pytest_cache .hypothesis
