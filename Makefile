# The README's commands. Every target sets up .venv (Python 3.10+) with the tested versions first.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
# The tests share two cores with the test runner: they keep torch and BLAS to one thread. Training (make train)
# uses the cores the machine has (torch's default).
test test-slow: export OMP_NUM_THREADS ?= 1
test test-slow: export MKL_NUM_THREADS ?= 1

.PHONY: install train test test-slow bench lint format reproduce docs clean

$(STAMP): pyproject.toml constraints.txt
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt -e ".[dev,zoo,docs,mpe,lbf]"
	@touch $(STAMP)

install: $(STAMP)

## Train GAXNet-QMIX on UAVURLLC-v0 with the constructor's defaults, zoo_configs/gaxnet_qmix_defaults.yml (RL Zoo layout under logs/).
train: $(STAMP)
	$(PY) -m sb3_gaxnet.train --algo gaxnet_qmix --env UAVURLLC-v0 --conf-file gaxnet_qmix_defaults --seed 0 --progress -f logs $(ARGS)

## The default test suite (fast); `make test-slow` runs the learning checks.
test: $(STAMP)
	$(PY) -m pytest -q $(ARGS)

test-slow: $(STAMP)
	$(PY) -m pytest -q -m slow $(ARGS)

## Throughput benchmarks (results go in the README).
bench: $(STAMP)
	$(PY) -m sb3_gaxnet.throughput $(ARGS)

## The paper's evaluation: every learner x 5 seeds at the paper's budget, then tables and figures.
reproduce: $(STAMP)
	$(PY) -m sb3_gaxnet.reproduce $(ARGS)

## The documentation (Sphinx; warnings are errors), built into docs/_build/html.
docs: $(STAMP)
	$(PY) -m sphinx -W --keep-going -b html docs docs/_build/html

lint: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .

format: $(STAMP)
	$(PY) -m ruff format .
	$(PY) -m ruff check --fix .

clean:
	rm -rf build dist *.egg-info .pytest_cache .ruff_cache
