# Two commands do all the set-up on a fresh machine: `make demo` and `make test`.
# Both create .venv if it is missing and install slipkit with its dependencies; `make test`
# also builds .venv-lerobot, LeRobot's own environment, for the LeRobot round-trip test.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.slipkit-installed
# LeRobot's own environment, for the LeRobot round-trip test only (requirements/lerobot-env.txt):
# torch 2.14.1 + torchvision 0.29.1 from this machine's wheel store (CUDA builds that run on
# the CPU; about 6 GB), LeRobot 0.4.4 without its torch pin. .venv keeps torch 2.13.0 CPU.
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

# The whole suite, the LeRobot round trip included (SLIPKIT_LEROBOT_PYTHON: there the test
# fails instead of skipping when LeRobot's environment is missing), on both cores: one
# worker per core, each test file on one worker (its module fixtures are built once).
PYTEST_WORKERS ?= 2
test: $(STAMP) $(LEROBOT_STAMP)
	$(VENV)/bin/lint-imports
	SLIPKIT_LEROBOT_PYTHON=$(LEROBOT_VENV)/bin/python $(PY) -m pytest -n $(PYTEST_WORKERS) --dist loadfile --durations=15

# The LeRobot round trip alone, against the real LeRobot in its own environment.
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
