# `make run` and `make test` do all set-up on a fresh machine: a virtual environment in .venv with the
# project and its test extras installed. Re-installs when pyproject.toml changes.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.stiffmill-installed

.PHONY: run test bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -c 'import sys; assert sys.version_info >= (3, 10), "stiffmill needs Python >= 3.10"'
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/stiffmill plan examples/square/square.aml --out out/square

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_state_cost.py
	$(BIN)/python benchmarks/bench_planning.py
	$(BIN)/python benchmarks/bench_compliance_units.py
	$(BIN)/python benchmarks/bench_gains.py
	$(BIN)/python benchmarks/bench_service.py
	$(BIN)/python benchmarks/bench_fmu.py

clean:
	rm -rf $(VENV) build *.egg-info
