# Quick start: `make demo`, then `make test`. Every target creates .venv
# by itself when it is missing.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: fmu test demo docs bench reference clean

# No system package is installed here: the tests of the ecos importer skip, with the reason, where Debian's
# libtbb12 is missing (.ci/run installs it).
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,plot,sweep,docs]'
	touch $(STAMP)

fmu: $(STAMP)
	$(PY) -m fmu_build --out build

# The suite on every core (pytest-xdist: each worker runs whole test files, with a temporary folder of its own);
# `.venv/bin/python -m pytest -q` runs it in one process, `-m 'not slow'` leaves out the slow tests.
test: $(STAMP)
	$(PY) -m pytest -q -n auto --dist loadfile

# The default ILC experiment (the paper's, Table 1's arm, 30 trials) into out/demo/.
demo: fmu
	rm -rf out/demo
	$(VENV)/bin/pyilc run --out out/demo

# The documentation site (Sphinx, MyST Markdown pages, the API from the docstrings) into docs/_build/html/;
# a warning fails the build.
docs: $(STAMP)
	rm -rf docs/_build docs/generated
	$(PY) -m sphinx -W --keep-going -b html -q docs docs/_build/html
	@echo "wrote docs/_build/html/index.html"

# Benchmarks: writes benchmarks/results.md (also printed) and benchmarks/results.json.
bench: $(STAMP)
	$(PY) -m benchmarks.run

# Regenerate the reference outputs under tests/reference (explicit only).
reference: $(STAMP)
	$(PY) tests/make_reference.py

clean:
	rm -rf build out
