# Set-up and the two everyday commands.  Everything installs into .venv from PyPI: no ROS needed.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip --disable-pip-version-check -q
PYTEST_ARGS ?=
DEMO_ARGS ?=

# the end-to-end tests again, one test at a time, with one CPU-bound process competing (conftest --busy)
E2E_TESTS ?= test/test_busy_rig.py test/test_monitor_e2e.py test/test_honest_loop.py test/test_session.py \
	test/test_ringing_e2e.py test/test_beam_e2e.py test/test_late_robot.py

.PHONY: demo lint test test-busy mutation venv clean

$(VENV)/bin/python:
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --upgrade pip

$(VENV)/.runtime: $(VENV)/bin/python setup.py setup.cfg package.xml
	$(PIP) install -e .
	touch $@

$(VENV)/.test: $(VENV)/.runtime
	$(PIP) install -e '.[test]'
	touch $@

venv: $(VENV)/.runtime

demo: $(VENV)/.runtime
	$(VENV)/bin/flexmove demo $(DEMO_ARGS)

# ruff's rules and format: pyproject.toml
lint: $(VENV)/.test
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

test: lint
	$(PY) -m pytest $(PYTEST_ARGS)

test-busy: $(VENV)/.test
	$(PY) -m pytest -n 0 --busy $(PYTEST_ARGS) $(E2E_TESTS)

# mutation testing of flexmove_ros/core (mutmut, pyproject.toml); MUTANTS: a glob of mutant names, e.g.
# 'flexmove_ros.core.deadlines*'; the scores afterwards: .venv/bin/mutmut results
MUTANTS ?=
mutation: $(VENV)/.test
	$(PIP) install 'mutmut==3.10.0'
	$(VENV)/bin/mutmut run --max-children 2 $(MUTANTS)

clean:
	rm -rf $(VENV) build install log mutants *.egg-info
