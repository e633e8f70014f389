# evaltool: two set-up commands (README): `make ablations` and `make test`. Both idempotent.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
SHARED_DATA ?= $(abspath ../shared/data)
export EVALTOOL_SHARED_DATA ?= $(SHARED_DATA)
# built benchmarks stay in the checkout's git-ignored datasets/build (outside make: the user cache, docs/datasets.md)
export EVALTOOL_DATASETS ?= $(CURDIR)/datasets/build
SYSTEM_LIBS := libgl1 libegl1 libusb-1.0-0 libgomp1 libx11-6

.PHONY: all setup system-libs ablations ablation-reference test test-fast bench lint clean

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
	$(PY) -m pip install -q -e '.[all,dev]'
	@touch $(STAMP)

setup: system-libs $(STAMP)

# The main job on the embedded benchmark. Until the ablation runner exists (a later issue), it runs
# the one ablation axis that needs no semantics: the waypoint candidate sets of SparseNav's loop, with
# the privileged oracle decision maker as a named stand-in for the VLM, plus the reference policy
# (the executor's upper bound). Tables come only from the saved run folders; the paper's values stand
# in their own labelled column. JOBS runs in parallel; LIMIT=N runs the first N episodes only.
EVALTOOL := $(VENV)/bin/evaltool
ABL_OUT := reports/out/ablations
ABL_SPLIT := --benchmark gen-r2r --split val_unseen
WAYPOINT_SETS := local frontier frontier+front frontier+front+sides
JOBS ?= 2
LIMIT ?=
ABL_LIMIT := $(if $(LIMIT),--limit $(LIMIT),)

ablations: setup
	$(EVALTOOL) datasets build
	$(MAKE) --no-print-directory -j$(JOBS) ablation-reference $(addprefix ablation-waypoints-,$(WAYPOINT_SETS))
	@for fmt in md csv tex; do \
	  $(EVALTOOL) report $(addprefix $(ABL_OUT)/waypoints/,$(WAYPOINT_SETS)) --label candidate_set \
	    --reference ablations/paper_waypoints.yaml --metrics sr,spl,ne,osr,ndtw --format $$fmt \
	    --title "Waypoint candidate sets, gen-r2r val_unseen, oracle decisions" > $(ABL_OUT)/waypoints.$$fmt || exit 2; \
	done
	$(EVALTOOL) report $(ABL_OUT)/reference --label policy --metrics sr,spl,ne,osr,ndtw --format md \
	  --title "Reference policy (executor upper bound), gen-r2r val_unseen" > $(ABL_OUT)/reference.md
	@echo; cat $(ABL_OUT)/waypoints.md; echo; cat $(ABL_OUT)/reference.md
	@echo; echo "tables: $(ABL_OUT)/waypoints.{md,csv,tex}, $(ABL_OUT)/reference.md; run folders under $(ABL_OUT)/"

ablation-reference:
	$(EVALTOOL) run $(ABL_SPLIT) --policy reference $(ABL_LIMIT) --out $(ABL_OUT)/reference --overwrite --quiet > /dev/null

ablation-waypoints-%:
	$(EVALTOOL) run $(ABL_SPLIT) --policy sparsenav-oracle --candidates $* $(ABL_LIMIT) --out $(ABL_OUT)/waypoints/$* --overwrite --quiet > /dev/null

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
