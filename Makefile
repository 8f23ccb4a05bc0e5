# lasalle: on a fresh machine with python3 and make, `make test` and `make report` are all the
# set-up.  Each creates .venv when it is missing and (re)installs the package with its test
# extras whenever pyproject.toml changes (the stamp file inside .venv records the install).

PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.lasalle-test-installed
BENCH_STAMP := $(VENV)/.lasalle-bench-installed
# pytest-xdist comes with the test extras; override e.g. `make test PYTEST_ARGS=-x`.
PYTEST_ARGS ?= -n 2 -q

.PHONY: test report bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -e ".[test]"
	touch $@

$(BENCH_STAMP): pyproject.toml $(STAMP)
	$(BIN)/python -m pip install -e ".[test,bench]"
	touch $@

test: $(STAMP)
	$(BIN)/python -m pytest $(PYTEST_ARGS)

report: $(STAMP)
	$(BIN)/python -m lasalle report --out report/

bench: $(BENCH_STAMP)
	$(BIN)/python benchmarks/run.py

clean:
	rm -rf report/ .pytest_cache/
