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

.PHONY: all setup system-libs ablations executor-check ablations-scaling scaling-check gate baseline test test-fast bench lint clean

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

# The main job: every table of the paper (evaltool/ablate/tables/*.yaml, see docs/ablations.md) through the
# resumable ablation runner; identical configs run once; rows whose component does not exist yet are
# listed as MISSING in the reports (never dropped). Reports under reports/out/ (README.md indexes them).
#   EPISODES=N|all   episodes per split (default 100, all with SIZE; all = the full splits)
#   SIZE=NAME        benchmark size (docs/datasets.md): large (>= 1,200 val_unseen episodes per benchmark over
#                    >= 60 scenes) or SCENESxEPISODES; built first; reports under reports/out-NAME/
#   QUICK=1          4 episodes per split into reports/out/quick (what `make test` gates)
#   JOBS=N           worker processes (default: the core count)
#   DECISIONS=NAME   the decision maker of every table's base (e.g. vlm: the rows whose axis language-rules
#                    cannot see, BEV view and frame memory, are then measured); reports under reports/out-NAME/
#   VLM_BASE_URL=URL, VLM_MODEL=NAME, VLM_API_KEY_ENV=VAR   the vlm maker's server, model, key variable
#   VLM_CACHE=DIR    replay the recorded reply cache in DIR (cache_mode replay-only: a miss is an error)
#   EXECUTOR=ray     run the work units as Ray tasks (default local: a process pool of JOBS workers)
#   ADDRESS=HOST:PORT  with EXECUTOR=ray: the head of a running Ray cluster (`ray start --head`, or
#                    `ray up deploy/ray-cluster.yaml`; docs/performance.md); without it a local Ray instance
#   SCALING=N        also measure --jobs 2 vs --jobs 1 on N episodes of the oracle waypoint table
#                    (SCALING_ROUNDS=K rounds, alternated; default 2; SCALING_TABLES=all: every
#                    table above instead, the suite's own mix of splits and rows)
EVALTOOL := $(VENV)/bin/evaltool
TABLES := main semantic waypoints grounding instruction_memory trigger bev waypoints_oracle
# the table files of table names (the tables ship with the package): $(call table_files,NAMES)
TABLES_DIR := evaltool/ablate/tables
table_files = $(addprefix $(TABLES_DIR)/,$(addsuffix .yaml,$(1)))
TABLE_FILES := $(call table_files,$(TABLES))
SIZE ?=
ABL_SIZE := $(filter-out default,$(SIZE))
EPISODES ?= $(if $(ABL_SIZE),all,100)
QUICK ?=
QUICK_EPISODES := 4
JOBS ?= $(shell nproc 2>/dev/null || echo 2)
SCALING ?=
ABL_EPISODES := $(if $(QUICK),$(QUICK_EPISODES),$(EPISODES))
DECISIONS ?=
VLM_BASE_URL ?=
VLM_MODEL ?=
VLM_API_KEY_ENV ?=
VLM_CACHE ?=
VLM_SET := decision_maker_config.client
ABL_SET := $(if $(DECISIONS),--set decision_maker=$(DECISIONS)) \
  $(if $(VLM_BASE_URL),--set $(VLM_SET).base_url=$(VLM_BASE_URL)) $(if $(VLM_MODEL),--set $(VLM_SET).model=$(VLM_MODEL)) \
  $(if $(VLM_API_KEY_ENV),--set $(VLM_SET).api_key_env=$(VLM_API_KEY_ENV)) \
  $(if $(VLM_CACHE),--set $(VLM_SET).cache_mode=replay-only --set $(VLM_SET).cache_dir=$(VLM_CACHE))
EXECUTOR ?= local
ADDRESS ?=
ABL_EXEC := $(if $(filter-out local,$(EXECUTOR)),--executor $(EXECUTOR)) $(if $(ADDRESS),--address $(ADDRESS))
ABL_OUT := $(if $(QUICK),reports/out/quick,reports/out$(if $(DECISIONS),-$(DECISIONS)))$(if $(ABL_SIZE),-$(ABL_SIZE))
BASELINE := reports/baseline.json

ablations: executor-check $(if $(SCALING),scaling-check) setup
	$(EVALTOOL) datasets build $(if $(ABL_SIZE),--size $(ABL_SIZE))
	$(EVALTOOL) ablate $(TABLE_FILES) --episodes $(ABL_EPISODES) --jobs $(JOBS) --out $(ABL_OUT) $(strip $(ABL_EXEC) $(ABL_SET) $(if $(ABL_SIZE),--size $(ABL_SIZE)))

# EXECUTOR and ADDRESS, checked before any work
executor-check:
	@case "$(EXECUTOR)" in local|ray) ;; *) echo "EXECUTOR=$(EXECUTOR): expected local or ray" >&2; exit 2;; esac
	@if [ -n "$(ADDRESS)" ] && [ "$(EXECUTOR)" != ray ]; then echo "ADDRESS=$(ADDRESS) is a Ray cluster's: give EXECUTOR=ray too" >&2; exit 2; fi
	@if [ -n "$(SCALING)" ]; then $(MAKE) --no-print-directory ablations-scaling; fi

# --jobs 2 vs --jobs 1 episodes/s, side by side on the same fresh work (fresh folders, no resume): with
# the defaults (--jobs 1 casts rays on every core, so it already uses both cores while it renders; each
# of the pool's workers casts on its share, one core here), and with one ray-casting thread in every
# process (EVALTOOL_CAST_THREADS=1: the process pool's own scaling). SCALING_TABLES: which tables
# (names in $(TABLES_DIR), default the oracle waypoint table; all: the suite's). SCALING_ROUNDS rounds, the four
# runs alternated in each; printed: each round's ratio and the ratio of each side's best round, and per
# round the bound from the episodes' own seconds (no start-up, no tail) with the pool's share of it.
SCALING_ROUNDS ?= 2
SCALING_TABLES ?= waypoints_oracle
SCALING_FILES = $(if $(filter all,$(SCALING_TABLES)),$(TABLE_FILES),$(call table_files,$(SCALING_TABLES)))
SCALING_RUN = $(EVALTOOL) ablate $(SCALING_FILES) --episodes $(or $(SCALING),6) --quiet --no-examples
# the scaling settings, checked before any work (also before the suite, when `make ablations SCALING=N`)
scaling-check:
	@case "$(SCALING_ROUNDS)" in ''|*[!0-9]*|0) echo "SCALING_ROUNDS=$(SCALING_ROUNDS): expected a positive integer" >&2; exit 2;; esac
	@if [ -z "$(strip $(SCALING_TABLES))" ]; then echo "SCALING_TABLES is empty: expected table names from $(TABLES_DIR) (e.g. waypoints_oracle) or all" >&2; exit 2; fi
	@for f in $(SCALING_FILES); do test -f "$$f" || { echo "SCALING_TABLES=$(SCALING_TABLES): no table $$f; expected names from $(TABLES_DIR) (without .yaml) or all" >&2; exit 2; }; done

ablations-scaling: scaling-check setup
	rm -rf reports/out/scaling
	@for r in $$(seq 1 $(SCALING_ROUNDS)); do \
	  echo "scaling round $$r of $(SCALING_ROUNDS)"; \
	  $(SCALING_RUN) --jobs 1 --out reports/out/scaling/jobs1-$$r > /dev/null && \
	  $(SCALING_RUN) --jobs 2 --out reports/out/scaling/jobs2-$$r > /dev/null && \
	  EVALTOOL_CAST_THREADS=1 $(SCALING_RUN) --jobs 1 --out reports/out/scaling/jobs1-t1-$$r > /dev/null && \
	  EVALTOOL_CAST_THREADS=1 $(SCALING_RUN) --jobs 2 --out reports/out/scaling/jobs2-t1-$$r > /dev/null || exit 1; \
	done
	@$(PY) -m evaltool.ablate.summary reports/out/scaling $(SCALING_ROUNDS)

# The CI regression gate: a fresh quick suite against the committed baseline, episode by episode (exit 1
# on a lost success or a metric worse than the baseline file's tolerance; 2 on a malformed baseline).
gate: setup
	rm -rf reports/out/quick
	$(EVALTOOL) datasets build
	$(EVALTOOL) ablate $(TABLE_FILES) --episodes $(QUICK_EPISODES) --jobs $(JOBS) --out reports/out/quick --quiet --no-examples
	$(EVALTOOL) regress --baseline $(BASELINE) @reports/out/quick/run_dirs.txt

# Regenerate the committed baseline from a fresh quick suite: explicit, never part of `make test`
# (keeps the tolerances of the baseline it replaces).
baseline: setup
	rm -rf reports/out/quick
	$(EVALTOOL) datasets build
	$(EVALTOOL) ablate $(TABLE_FILES) --episodes $(QUICK_EPISODES) --jobs $(JOBS) --out reports/out/quick --quiet --no-examples
	$(EVALTOOL) regress --baseline $(BASELINE) --update @reports/out/quick/run_dirs.txt

test: setup
	$(VENV)/bin/ruff check evaltool tests benchmarks
	$(VENV)/bin/lint-imports --no-logo --no-cache
	$(PY) -m pytest -q
	$(MAKE) --no-print-directory gate

test-fast: setup
	$(PY) -m pytest -q -m "not slow"

bench: setup
	$(PY) benchmarks/run_all.py

lint: setup
	$(VENV)/bin/ruff check evaltool tests benchmarks

clean:
	rm -rf $(VENV) *.egg-info .pytest_cache .ruff_cache
