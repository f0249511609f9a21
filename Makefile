# Two set-up commands for a fresh machine (see README): `make demo` and `make test`.
# Both create the venv from pyproject.toml on first use (python3 resolves to 3.12 via .python-version).
VENV ?= .venv
PY := $(VENV)/bin/python
export MUJOCO_GL ?= egl
export HF_HUB_OFFLINE ?= 1
DEMO_DIR ?= outputs/demo

.PHONY: install test test-fast demo check bench clean

$(VENV)/.installed: pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $@

install: $(VENV)/.installed

test: install
	$(PY) -m pytest -q

test-fast: install
	$(PY) -m pytest -q -m "not slow"

demo: install
	DEMO_DIR=$(DEMO_DIR) PY=$(PY) bash examples/demo.sh

check: install
	$(VENV)/bin/lerobot-dextac-check --seeds 20

bench: install
	$(VENV)/bin/lerobot-dextac-bench --json outputs/bench.json

clean:
	rm -rf $(VENV) outputs
