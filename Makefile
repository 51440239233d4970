# Two commands do all the set-up on a fresh machine: `make demo` and `make test`.
# Both create .venv if it is missing and install slipkit with its dependencies.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.slipkit-installed
# LeRobot's own environment, for the LeRobot round-trip test only (requirements/lerobot-env.txt).
LEROBOT_VENV ?= .venv-lerobot
LEROBOT_STAMP := $(LEROBOT_VENV)/.installed
export OMP_NUM_THREADS ?= 1
export MUJOCO_GL ?= egl

.PHONY: demo test test-lerobot bench lint format clean

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	# torch first, pinned: the CPU build on this disk (an unpinned torch pulls CUDA, GBs).
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e '.[dev,train,rl,rerun,hardware]'
	@touch $(STAMP)

$(LEROBOT_STAMP): requirements/lerobot-env.txt
	@test -x $(LEROBOT_VENV)/bin/python || $(PYTHON) -m venv $(LEROBOT_VENV)
	$(LEROBOT_VENV)/bin/python -m pip install -q -r requirements/lerobot-env.txt
	$(LEROBOT_VENV)/bin/python -m pip install -q --no-deps lerobot==0.4.4
	@touch $(LEROBOT_STAMP)

demo: $(STAMP)
	$(VENV)/bin/slipkit demo

test: $(STAMP)
	$(VENV)/bin/lint-imports
	$(PY) -m pytest

# The LeRobot round trip against the real LeRobot in its own environment. Not part of
# `make test`: that environment needs a CUDA build of torch 2.14.1 + torchvision (about
# 5.5 GB; see requirements/lerobot-env.txt), which this project does not pull by default.
test-lerobot: $(STAMP) $(LEROBOT_STAMP)
	SLIPKIT_LEROBOT_PYTHON=$(LEROBOT_VENV)/bin/python $(PY) -m pytest tests/test_lerobot_roundtrip.py

bench: $(STAMP)
	$(PY) benchmarks/bench_pivot_world.py
	$(PY) benchmarks/bench_dpm_runtime.py
	$(PY) benchmarks/bench_hand_world.py
	$(PY) benchmarks/bench_flex_reference.py

lint: $(STAMP)
	$(VENV)/bin/ruff check src tests benchmarks
	$(VENV)/bin/ruff format --check src tests benchmarks

format: $(STAMP)
	$(VENV)/bin/ruff format src tests benchmarks
	$(VENV)/bin/ruff check --fix src tests benchmarks

clean:
	rm -rf $(VENV) $(LEROBOT_VENV) runs .pytest_cache
