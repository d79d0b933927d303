# Every target creates .venv and installs the project into it on first use (idempotent).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
SEEDS ?= 20
JOBS ?=
# what a plain `pytest` selects (pyproject.toml addopts): a -m on the command line replaces it
DEFAULT := not slow and not browser

.PHONY: test test-one-process test-slow test-explore test-browser compare quick fit report bench lint format clean

# .ci/constraints.txt pins every package to the versions last tested, so a new machine
# resolves the same set (the ranges in pyproject.toml alone let a newer patch release in)
$(STAMP): pyproject.toml .ci/constraints.txt
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade "pip>=24"
	$(PY) -m pip install --quiet -c .ci/constraints.txt -e ".[dev]"
	touch $(STAMP)

# `ci` hypothesis profile: derandomized, no example database (the same examples on every run).
# The suite on both cores (pytest-xdist; a file's tests stay in one worker, so its module
# fixtures are built once), then the tests marked `serial` alone (signals, wall-clock bounds)
test: $(STAMP)
	$(PY) -m pytest -q --hypothesis-profile=ci -n 2 --dist loadgroup --no-loadscope-reorder -m "$(DEFAULT) and not serial"
	$(PY) -m pytest -q --hypothesis-profile=ci -m "$(DEFAULT) and serial"

# the same tests in one process with xdist not loaded (what `.ci/run` also runs)
test-one-process: $(STAMP)
	$(PY) -m pytest -q --hypothesis-profile=ci -p no:xdist

test-slow: $(STAMP)
	$(PY) -m pytest -q -m slow --hypothesis-profile=ci

# the report in headless Chromium (Debian's package, installed with apt-get when missing);
# screenshots of the first screens go to reports/screenshots/
test-browser: $(STAMP)
	command -v chromium || (apt-get update && apt-get install -y chromium)
	$(PY) -m pytest -q -m browser --hypothesis-profile=ci tests/test_browser.py

# random exploration of the property tests: new examples on every run (not for CI)
test-explore: $(STAMP)
	$(PY) -m pytest -q --hypothesis-profile=explore tests/test_bad_input.py tests/test_scenario.py

compare: $(STAMP)
	$(PY) -m workbench compare --seeds $(SEEDS) $(if $(JOBS),--jobs $(JOBS),)

quick: $(STAMP)
	$(PY) -m workbench compare --quick --out reports-quick

# the paper's readings fitted to Tables 3, 5 and 7 (docs/search.md, "fit"): its own runs into
# reports/fit/ (resumable), then the report re-rendered, which shows the outcome
fit: $(STAMP)
	$(PY) -m workbench study examples/studies/fit_paper.toml --out reports/fit --resume $(if $(JOBS),--jobs $(JOBS),)
	$(PY) -m workbench report

report: $(STAMP)
	$(PY) -m workbench report

bench: $(STAMP)
	$(PY) -m workbench bench --out reports/bench.json

# ruff, the import contracts, and vulture for unused code (settings in pyproject.toml)
lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/lint-imports
	$(VENV)/bin/vulture

format: $(STAMP)
	$(VENV)/bin/ruff check --fix .
	$(VENV)/bin/ruff format .

clean:
	rm -rf $(VENV) .pytest_cache reports-quick
