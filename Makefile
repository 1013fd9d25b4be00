# plugflow: `make help` lists the front doors. Everything is built once, in the release profile.
SHELL := bash
CARGO ?= cargo
BIN := target/release/plugflow
RUNS := data/runs
SCENES := pipelines/scenes
SOURCES := $(shell find crates -name '*.rs' -o -name Cargo.toml) Cargo.toml Cargo.lock

.PHONY: help build test validate figures bench clean
.DEFAULT_GOAL := help

help: ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  make %-10s %s\n", $$1, $$2}'

$(BIN): $(SOURCES)
	$(CARGO) build --release --locked --bin plugflow
	@touch $@

build: $(BIN) ## build the plugflow binary (release)

test: ## unit, integration and physics-validation tests (release; ~2.5 min on 2 cores after a ~1 min build)
	$(CARGO) test --release --locked --workspace

validate: ## the physics validation alone, with its numbers printed
	$(CARGO) test --release --locked -p plugflow-validation -- --nocapture --test-threads 1

# The main job. At this stage of the project (issue 2) the pipeline is one run of the standard fluid; the
# analysis and figures come with later issues. Each output depends on its scene and the binary.
$(RUNS)/fluid/summary.json: $(SCENES)/fluid.toml $(BIN)
	$(BIN) simulate $< --out $(@D) --steps 2000

figures: $(RUNS)/fluid/summary.json ## run the default pipeline (for now: the standard fluid) and print its summary
	@echo "plugflow: no figures yet (the analysis and report stages are later issues); summary of $(RUNS)/fluid:"
	@cat $<; echo

bench: $(BIN) ## particle-steps/s on the standard fluid, 1 and 2 threads, beside LAMMPS where it can run
	pipelines/bench/fluid-vs-lammps.sh

clean: ## remove build outputs and generated runs
	$(CARGO) clean
	rm -rf $(RUNS) reports/bench
