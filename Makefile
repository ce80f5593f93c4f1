# `make test` and `make eval` each create .venv and install what they need.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip
export SDL_VIDEODRIVER ?= dummy
export SDL_AUDIODRIVER ?= dummy
export PYGAME_HIDE_SUPPORT_PROMPT := 1

.PHONY: install test test-full eval paper-report bench lint format clean

$(VENV)/.installed: pyproject.toml setup.py pursuit_env/_kernel.c pursuit_env/_kernel_build.py
	$(PYTHON) -m venv $(VENV)
	$(PIP) install -q --upgrade pip
	$(PIP) install -q torch==2.13.0  # the local CPU wheel, before anything that needs torch
	$(PIP) install -q -e ".[dev,train]"
	touch $@

install: $(VENV)/.installed

lint: install
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

test: install lint
	$(PY) -m pytest -q -m "not full" -p no:cacheprovider

test-full: install lint
	PURSUIT_FULL=1 $(PY) -m pytest -q -p no:cacheprovider

eval: install
	$(VENV)/bin/pursuit-eval --paper --overwrite --out results/paper
	$(VENV)/bin/pursuit-demo --scenario dense --method becbvc --evader mcp --seed 8 --save results/demo.gif

paper-report: eval
	$(PY) -c "from pathlib import Path; from eval.paper import publish; print(publish(Path('results/paper'), Path('docs')))"

bench: install
	$(PY) benchmarks/env_step.py
	$(PY) benchmarks/controller_step.py

format: install
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

clean:
	rm -rf $(VENV) results build *.egg-info
