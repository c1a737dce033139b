# Set-up and the two everyday commands.  Everything installs into .venv from PyPI: no ROS needed.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip --disable-pip-version-check -q
PYTEST_ARGS ?=
DEMO_ARGS ?=

.PHONY: demo test venv clean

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

test: $(VENV)/.test
	$(PY) -m pytest $(PYTEST_ARGS)

clean:
	rm -rf $(VENV) build install log *.egg-info
