# plugflow: `make help` lists the front doors. Everything is built once, in the release profile.
SHELL := bash
CARGO ?= cargo
BIN := target/release/plugflow
RUNS := data/runs
SCENES := pipelines/scenes
SOURCES := $(shell find crates -name '*.rs' -o -name Cargo.toml) Cargo.toml Cargo.lock

.PHONY: help build test validate figures bench sample-run clean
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

test: $(PYENV)/bin/python ## unit, integration and physics-validation tests (release; ~31 min on 2 cores, build included)
	PLUGFLOW_PYTHON=$(abspath $(PYENV)/bin/python) $(CARGO) test --release --locked --workspace

validate: ## the physics validation alone, with its numbers printed
	$(CARGO) test --release --locked -p plugflow-validation -- --nocapture --test-threads 1

# The main job. At this stage of the project (issues 2 and 3) the pipeline is one run of the standard fluid and a
# picture of each wall topology; the analysis and the paper's figures come with later issues. Each output depends
# on its scene and the binary.
FIGURES := reports/figures
WALLS := planar sinusoid sawtooth square
$(RUNS)/fluid/summary.json: $(SCENES)/fluid.toml $(BIN)
	$(BIN) simulate $< --out $(@D) --steps 2000

$(FIGURES)/walls-planar.png: $(SCENES)/channel-fluid.toml $(BIN)
	$(BIN) draw-walls $< --out $(basename $@)
$(FIGURES)/walls-%.png: $(SCENES)/channel-%.toml $(BIN)
	$(BIN) draw-walls $< --out $(basename $@)

figures: $(RUNS)/fluid/summary.json $(WALLS:%=$(FIGURES)/walls-%.png) ## run the default pipeline and draw its figures
	@echo "plugflow: the analysis and the paper's figures are later issues; so far, the summary of $(RUNS)/fluid:"
	@cat $<; echo
	@echo "and the wall topologies: $(WALLS:%=$(FIGURES)/walls-%.png) (and .svg)"

bench: $(BIN) ## particle-steps/s: standard fluid (1 and 2 threads, beside LAMMPS), recording and colloid cost; analysis speed
	pipelines/bench/fluid-vs-lammps.sh
	pipelines/bench/recording.sh
	pipelines/bench/suspension.sh
	pipelines/bench/analysis.sh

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
	rm -rf $(RUNS) reports/bench $(FIGURES) $(PYENV)
