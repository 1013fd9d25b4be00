# plugflow: `make help` lists the front doors. Everything is built once, in the release profile.
SHELL := bash
CARGO ?= cargo
BIN := target/release/plugflow
RUNS := data/runs
SCENES := pipelines/scenes
SOURCES := $(shell find crates -name '*.rs' -o -name Cargo.toml) Cargo.toml Cargo.lock

.PHONY: help build test validate figures bench sample-run clean walls paper-scale
.DEFAULT_GOAL := help

help: ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  make %-10s %s\n", $$1, $$2}'

$(BIN): $(SOURCES)
	$(CARGO) build --release --locked --bin plugflow
	@touch $@

build: $(BIN) ## build the plugflow binary (release)

# Python with the clients the recording tests check the files against (pyarrow, mcap), in a local venv.
PYENV := .venv
$(PYENV)/bin/python: tests/clients/requirements.txt
	python3 -m venv $(PYENV)
	$(PYENV)/bin/pip install --quiet --disable-pip-version-check -r $<
	@touch $@

test: $(PYENV)/bin/python ## formatting and clippy (warnings are errors), unit, integration and physics-validation tests, the pipeline's wiring and its report in headless Chromium, the SLURM backend on a one-node cluster where one answers (release; 32–58 min on 2 cores from a fresh clone as the shared host's speed varies, of which the build 16–32 and clippy 3–4)
	rm -rf target/test-reports
	$(CARGO) fmt --check
	$(CARGO) clippy --release --locked --workspace --all-targets -- -D warnings
	PLUGFLOW_PYTHON=$(abspath $(PYENV)/bin/python) $(CARGO) test --release --locked --workspace
	bash tests/pipeline/check.sh
	bash tests/pipeline/slurm.sh
	@cat target/test-reports/*.txt 2>/dev/null || true

validate: ## the physics validation alone, with its numbers printed (selected from the workspace, so that it reuses the build of `make test`: `-p` alone would unify features differently and rebuild every dependency)
	$(CARGO) test --release --locked --workspace --test validation -- --nocapture --test-threads 1

# The main job: a pipeline (docs/pipelines.md). `plugflow pipeline plan` expands pipelines/$(PIPELINE).toml into
# one scene per run and a fragment of make rules ($(PIPELINE_DATA)/pipeline.mk: run ← scene + binary, analysis
# ← run + settings + binary, figure ← tables, report ← figures), which the inner make includes; every file is
# rewritten only when its content changes, so an analysis setting reruns no simulation. Independent runs go in
# parallel (JOBS, default the number of cores; each run uses the pipeline's `threads`).
PIPELINE ?= quick
PIPELINE_FILE ?= pipelines/$(PIPELINE).toml
PIPELINE_DATA ?= data/pipelines/$(PIPELINE)
PIPELINE_REPORTS ?= reports/$(PIPELINE)
JOBS ?= $(shell nproc)
PLAN_MK := $(PIPELINE_DATA)/pipeline.mk
export PIPELINE PIPELINE_FILE PIPELINE_DATA PIPELINE_REPORTS

# The paper-scale runs' derived tables are committed (data/paper-scale, made by `make paper-scale` from the
# sensitivity pipeline's runs); every `make figures` draws their report too (seconds) and the pipeline's page
# carries their tables.
PAPER_SCALE := data/paper-scale
BACKEND ?= make
figures: $(BIN) ## run the pipeline (PIPELINE=quick by default; PIPELINE=paper, sensitivity, validation) and write its report, with the committed paper-scale runs' report beside it; BACKEND=slurm submits it to SLURM
ifeq ($(BACKEND),slurm)
	@$(MAKE) --no-print-directory submit
else
	@start=$$(date +%s); $(MAKE) --no-print-directory -j$(JOBS) pipeline $(PAPER_SCALE_REPORT) && \
	  echo "plugflow: pipeline $(PIPELINE) done in $$(( $$(date +%s) - start )) s (build excluded): $(PIPELINE_REPORTS)/report.md, $(PIPELINE_REPORTS)/index.html"
endif

# The committed paper-scale report: redrawn when its tables or the binary change.
PAPER_SCALE_REPORT := $(if $(wildcard $(PAPER_SCALE)/plan.json),reports/paper-scale/index.html)
reports/paper-scale/index.html: $(shell find $(PAPER_SCALE) -type f 2>/dev/null) $(BIN)
	@echo 'draw the paper-scale report'
	@$(BIN) report all --plan $(PAPER_SCALE)/plan.json

paper-scale: $(BIN) ## copy the sensitivity pipeline's derived tables (no frames) to data/paper-scale for committing (after PIPELINE=sensitivity make figures)
	bash pipelines/studies/paper-scale.sh data/pipelines/sensitivity $(PAPER_SCALE)

# A run depends on the engine that made it, an analysis on the analysis code: each stamp holds a hash of those
# sources and is rewritten only when they change (at parse time, so `make -n` sees it too), so a change to the
# report or the command line redraws figures and reruns no simulation. Figures and the page depend on the binary.
STAMPS ?= data/stamps
ENGINE_STAMP := $(STAMPS)/engine
ANALYSIS_STAMP := $(STAMPS)/analysis
ENGINE_SOURCES = $(shell find crates/core crates/forces crates/schema crates/sim crates/record crates/run -name '*.rs' -o -name Cargo.toml | sort) \
  Cargo.lock
ANALYSIS_SOURCES = $(shell find crates/schema crates/analysis -name '*.rs' -o -name Cargo.toml | sort) Cargo.lock
stamp = $(shell mkdir -p $(dir $(1)); h=$$(cat $(2) | sha256sum | cut -c1-16); [ "$$(cat $(1) 2>/dev/null)" = "$$h" ] || echo $$h > $(1))

# The rules of the pipeline exist only once it is planned; only the inner make (goal `pipeline` or `submit`, or
# PIPELINE_RULES=1) reads them.
ifneq ($(filter pipeline submit,$(MAKECMDGOALS))$(PIPELINE_RULES),)
$(call stamp,$(ENGINE_STAMP),$(ENGINE_SOURCES))
$(call stamp,$(ANALYSIS_STAMP),$(ANALYSIS_SOURCES))
include $(PLAN_MK)
endif

$(PLAN_MK): $(PIPELINE_FILE) $(BIN)
	$(BIN) pipeline plan $(PIPELINE_FILE) --name $(PIPELINE) --data $(PIPELINE_DATA) --reports $(PIPELINE_REPORTS)

.PHONY: pipeline
pipeline: $(PLAN_MK) $(PIPELINE_REPORT)

# BACKEND=slurm: the runs make would remake (its own dry run says which) go to SLURM as job arrays, and a job
# after them runs this Makefile for the analyses, figures and report (docs/pipelines.md). SUBMIT_ARGS are passed
# on (--partition P, --account A, --time-limit MIN, --dry-run).
.PHONY: submit
submit: $(PLAN_MK)
	@stale=$$($(MAKE) -n --no-print-directory PIPELINE_RULES=1 $(PIPELINE_RUN_TARGETS) 2>/dev/null | \
	  sed -n "s/^echo 'simulate \([^ ']*\).*/\1/p"); \
	$(BIN) pipeline submit --plan $(PIPELINE_DATA)/plan.json $(SUBMIT_ARGS) \
	  --make "$(MAKE) --no-print-directory PIPELINE=$(PIPELINE) PIPELINE_FILE=$(PIPELINE_FILE) PIPELINE_DATA=$(PIPELINE_DATA) PIPELINE_REPORTS=$(PIPELINE_REPORTS)" $$stale

WALLS := planar sinusoid sawtooth square
reports/walls/walls-planar.png: $(SCENES)/channel-fluid.toml $(BIN)
	$(BIN) draw-walls $< --out $(basename $@)
reports/walls/walls-%.png: $(SCENES)/channel-%.toml $(BIN)
	$(BIN) draw-walls $< --out $(basename $@)
walls: $(WALLS:%=reports/walls/walls-%.png) ## draw a slice through each wall topology (reports/walls/)

bench: $(BIN) ## particle-steps/s: standard fluid (1 and 2 threads, beside LAMMPS), recording and colloid cost; analysis speed; scaling 5 000-500 000 particles; distance to the machine's bandwidth and arithmetic ceilings
	pipelines/bench/fluid-vs-lammps.sh
	pipelines/bench/recording.sh
	pipelines/bench/suspension.sh
	pipelines/bench/against-commit.sh
	pipelines/bench/against-commit.sh 4 1500 1 17edb26 side
	pipelines/bench/analysis.sh
	pipelines/bench/scaling.sh
	pipelines/bench/ceiling.sh

# The small recorded run the analysis tests read (docs/analysis.md). Shipped in the repository, so it is rebuilt
# only on request, never as a side effect of a new binary.
sample-run: $(BIN) ## regenerate data/sample-run, the recorded run shipped for the analysis tests
	rm -rf data/sample-run.tmp && $(BIN) simulate $(SCENES)/sample-channel.toml --out data/sample-run.tmp --threads 2
	rm -rf data/sample-run && mkdir -p data/sample-run
	cd data/sample-run.tmp && cp -r scene.toml manifest.json summary.json packing.json thermo.csv profile.csv \
	  walls.parquet particles.parquet thermo.parquet ../sample-run/
	rm -rf data/sample-run.tmp
	du -sh data/sample-run

clean: ## remove build outputs and generated runs
	$(CARGO) clean
	rm -rf $(RUNS) data/pipelines data/stamps reports/bench reports/walls reports/quick reports/paper reports/paper-scale reports/sensitivity reports/validation $(PYENV)
