# `make test` and `make eval` each create .venv and install what they need.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip
export SDL_VIDEODRIVER ?= dummy
export SDL_AUDIODRIVER ?= dummy
export PYGAME_HIDE_SUPPORT_PROMPT := 1

.PHONY: install test test-full chromium eval paper-report bench bench-quick lint format docs clean

LOCK := requirements-lock.txt
# every install goes through the lock file (pip constraints): the versions CI tested
PIPC := $(PIP) install -q -c $(LOCK)

$(VENV)/.installed: pyproject.toml setup.py pursuit_env/_kernel.c pursuit_env/_kernel_build.py agents/_kernel.c agents/_kernel_build.py $(LOCK)
	$(PYTHON) -m venv $(VENV)
	$(PIP) install -q --upgrade "pip>=24,<27"
	$(PIPC) torch==2.13.0  # the local CPU wheel, before anything that needs torch
	$(PIPC) -e ".[dev,train,torchrl]"
	touch $@

# the statistical suites also run the BenchMARL, RLlib and Ray tests
$(VENV)/.installed-full: $(VENV)/.installed
	$(PIPC) -e ".[dev,train,torchrl,benchmarl,rllib,ray]"
	touch $@

install: $(VENV)/.installed

lint: install
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

test: install lint
	PURSUIT_LOCKED=1 $(PY) -m pytest -q -m "not full" -p no:cacheprovider

# the browser test's browser (tests/eval/test_report_html.py; make test skips that test without it)
chromium:
	@test -x /usr/bin/chromium || (apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium)

test-full: chromium $(VENV)/.installed-full lint
	PURSUIT_LOCKED=1 PURSUIT_FULL=1 $(PY) -m pytest -q -p no:cacheprovider

eval: install
	$(VENV)/bin/pursuit-eval --paper --overwrite --out results/paper
	$(VENV)/bin/pursuit-demo --scenario dense --method becbvc --evader mcp --seed 8 --save results/demo.gif

paper-report: eval
	$(PY) -c "from pathlib import Path; from eval.paper import publish; print(publish(Path('results/paper'), Path('docs')))"

bench: install
	$(PY) benchmarks/env_step.py
	$(PY) benchmarks/controller_step.py
	$(PY) benchmarks/shield_cost.py

bench-quick: install  # every benchmark for a few steps (also run by make test)
	for f in benchmarks/*.py; do $(PY) $$f --quick || exit 1; done

format: install
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

docs: install  # regenerate the generated parts of docs/ (tests/test_docs.py checks them)
	$(PY) -m pursuit_env.reference

clean:
	rm -rf $(VENV) results build *.egg-info
