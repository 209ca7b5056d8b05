# Two entry points for a fresh machine (Linux, Python 3.10+, no GPU):
#   make run    set up .venv and train a small default run (a few minutes on one core)
#   make test   set up .venv and run the test suite
# Both are idempotent: the virtual environment is built once and reused while
# pyproject.toml and requirements/tested.txt stay unchanged.

PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
PYTEST_ARGS ?=

.PHONY: setup run test bench clean-venv

$(STAMP): pyproject.toml requirements/tested.txt
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	# torch first and pinned: an unpinned torch would pull a multi-GB CUDA build.
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -c requirements/tested.txt -e ".[test]"
	touch $(STAMP)

setup: $(STAMP)

run: $(STAMP)
	$(PY) -m qdrl_torchrl.train +experiment=quickstart

test: $(STAMP)
	# one pytest worker per core (pytest-xdist): the suite is mostly subprocess training runs
	$(PY) -m pytest -n auto $(PYTEST_ARGS)

bench: $(STAMP)
	$(PY) benchmarks/env_step.py
	$(PY) benchmarks/circuit.py
	$(PY) benchmarks/train_step.py

clean-venv:
	rm -rf $(VENV)
