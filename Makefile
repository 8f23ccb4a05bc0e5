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

# The browser tests of `lasalle serve` drive Debian's chromium through Playwright
# (`playwright install` cannot download here); install it when it is missing.
CHROMIUM := /usr/bin/chromium
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

.PHONY: test report bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -e ".[test]"
	touch $@

$(BENCH_STAMP): pyproject.toml $(STAMP)
	$(BIN)/python -m pip install -e ".[test,bench]"
	touch $@

$(CHROMIUM):
	$(SUDO) apt-get update -qq && $(SUDO) apt-get install -y -qq chromium

test: $(STAMP) | $(CHROMIUM)
	LASALLE_REQUIRE_BROWSER=1 $(BIN)/python -m pytest $(PYTEST_ARGS)

report: $(STAMP)
	$(BIN)/python -m lasalle report --out report/

# The sweep benchmark at the issue's sizes (100 000 runs; a 1 000 000-run memory sweep) takes
# about 20 minutes on 2 cores; e.g. `make bench BENCH_SWEEP_ARGS="--runs 20000 --rounds 4
# --memory-runs 100000"` for a quick look.
BENCH_SWEEP_ARGS ?=

bench: $(BENCH_STAMP)
	$(BIN)/python benchmarks/run.py
	$(BIN)/python benchmarks/sweep.py $(BENCH_SWEEP_ARGS)

clean:
	rm -rf report/ .pytest_cache/

# The documentation site (mkdocs + Material + mkdocstrings; mkdocs.yml): docs/*.md and the API
# reference generated from the docstrings, into site/ (open site/index.html; no network needed).
# --strict: a broken link or a public name without a docstring fails the build.
DOCS_STAMP := $(VENV)/.lasalle-docs-installed

$(DOCS_STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -e ".[docs]"
	touch $@

.PHONY: docs
docs: $(DOCS_STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/python -m mkdocs build --strict
