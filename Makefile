# Two set-up commands for a fresh machine (see README): `make demo` and `make test`.
# Both create the venv from pyproject.toml on first use (python3 resolves to 3.12 via .python-version).
VENV ?= .venv
PY := $(VENV)/bin/python
# python3.12 where it exists (pyenv shim or system), else python3 (resolved by .python-version).
PYTHON ?= $(shell command -v python3.12 2>/dev/null || command -v python3)
export MUJOCO_GL ?= egl
export HF_HUB_OFFLINE ?= 1
DEMO_DIR ?= outputs/demo
# Test processes (pytest-xdist): the suite is CPU-bound, one per core of the 2-core machines it runs on.
PYTEST_WORKERS ?= 2

.PHONY: install test test-fast demo check experiments bench clean

$(VENV)/.installed: pyproject.toml
	@bash tools/ffmpeg_libs.sh
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 12) else "lerobot_dextac needs Python >= 3.12; $(PYTHON) is " + sys.version.split()[0])'
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $@

install: $(VENV)/.installed

test: install
	$(VENV)/bin/ruff check .
	$(PY) -m pytest -q -n $(PYTEST_WORKERS) --durations=25

test-fast: install
	$(VENV)/bin/ruff check .
	$(PY) -m pytest -q -n $(PYTEST_WORKERS) -m "not slow"

demo: install
	DEMO_DIR=$(DEMO_DIR) PY=$(PY) bash examples/demo.sh

check: install
	$(VENV)/bin/lerobot-dextac-check --first_seed=1000 --seeds=20

# Every suite: the paper's Tables I-III and Figs. 5-8 from learned policies, and the robustness curves
# (resumable: rerun to continue; about 20 h at paper scale on a 2-core AVX2 CPU, docs/experiments.md). SCALE=smoke|small|paper
SCALE ?= paper
experiments: install
	$(VENV)/bin/lerobot-dextac-experiments --suite=all --scale=$(SCALE) --out=outputs/exp_$(SCALE)

bench: install
	$(VENV)/bin/lerobot-dextac-bench --json=outputs/bench.json

clean:
	rm -rf $(VENV) outputs
