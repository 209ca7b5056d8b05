# Two entry points for a fresh machine (Linux, Python 3.10+, no GPU):
#   make run    set up .venv and train a small default run (a few minutes on one core)
#   make test   set up .venv and run the test suite
#   make test-cluster   the cluster tests: sweeps on a local SLURM (scripts/local-slurm.sh)
# All are idempotent: the virtual environment is built once and reused while
# pyproject.toml and requirements/tested.txt stay unchanged.

PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
PYTEST_ARGS ?=
# Where pip gets torch. Empty (the default): pip's own configured index only, as for every other
# package. On a fresh Linux machine, PyPI's torch wheel is the CUDA build (several GB); for the
# small CPU build: make TORCH_INDEX=https://download.pytorch.org/whl/cpu
TORCH_INDEX ?=

.PHONY: setup run test test-cluster bench clean-venv

$(STAMP): pyproject.toml requirements/tested.txt
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	# torch first and pinned (the tested 2.13.0; the package's torch cap keeps pip from replacing it)
	$(PY) -m pip install --quiet torch==2.13.0 $(if $(TORCH_INDEX),--index-url $(TORCH_INDEX))
	$(PY) -m pip install --quiet -c requirements/tested.txt -e ".[test]"
	touch $(STAMP)

setup: $(STAMP)

run: $(STAMP)
	$(PY) -m qdrl_torchrl.train +experiment=quickstart

test: $(STAMP)
	# one pytest worker per core (pytest-xdist): the suite is mostly subprocess training runs;
	# the cluster tests are left out (pyproject.toml's addopts: -m 'not cluster')
	$(PY) -m pytest -n auto $(PYTEST_ARGS)

test-cluster: $(STAMP)
	# real sweeps on a local SLURM that the tests bring up and down (root, Debian; skipped with a
	# one-line reason where it cannot start); one process: the jobs take the cores
	$(PY) -m pytest -m cluster tests/cluster $(PYTEST_ARGS)

bench: $(STAMP)
	$(PY) benchmarks/env_step.py
	$(PY) benchmarks/circuit.py
	$(PY) benchmarks/train_step.py

clean-venv:
	rm -rf $(VENV)
