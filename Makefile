# evaltool: two set-up commands (README): `make ablations` and `make test`. Both idempotent.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
SHARED_DATA ?= $(abspath ../shared/data)
export EVALTOOL_SHARED_DATA ?= $(SHARED_DATA)
SYSTEM_LIBS := libgl1 libegl1 libusb-1.0-0 libgomp1 libx11-6

.PHONY: all setup system-libs ablations test test-fast bench lint clean

all: test

# System libraries open3d links against; installed when running as root and missing.
system-libs:
	@missing=""; for p in $(SYSTEM_LIBS); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = "0" ] && command -v apt-get >/dev/null; then \
	    echo "installing system libraries:$$missing"; \
	    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing >/dev/null); \
	  else echo "warning: missing system libraries:$$missing (open3d needs them; install as root)"; fi; \
	fi

$(STAMP): pyproject.toml | system-libs
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip setuptools wheel
	$(PY) -m pip install -q -e '.[dev]'
	@touch $(STAMP)

setup: system-libs $(STAMP)

ablations: setup
	$(VENV)/bin/evaltool ablations run --out reports/out

test: setup
	$(VENV)/bin/ruff check evaltool tests benchmarks
	$(PY) -m pytest -q

test-fast: setup
	$(PY) -m pytest -q -m "not slow"

bench: setup
	$(PY) benchmarks/run_all.py

lint: setup
	$(VENV)/bin/ruff check evaltool tests benchmarks

clean:
	rm -rf $(VENV) *.egg-info .pytest_cache .ruff_cache
