# Boombox — one entry point. `make help` lists the targets.

SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(VENV)/bin/pip
export PYO3_PYTHON := $(abspath $(PY))
# Two busy math threads on two cores stall each other: tests and benches pin them to one.
export OMP_NUM_THREADS ?= 1
export MKL_NUM_THREADS ?= 1
export CARGO_TERM_COLOR ?= never
# Property tests draw their cases from a fixed seed, so that a run can be repeated; another seed
# explores other cases: `make test-rust PROPTEST_RNG_SEED=$$RANDOM`.
export PROPTEST_RNG_SEED ?= 20211108

WHEEL_SRC := $(shell find python/boombox_rs/src python/boombox_rs/python crates -name '*.rs' -o -name '*.py' -o -name '*.pyi' -o -name 'Cargo.toml' | grep -v '/tests/') Cargo.toml python/boombox_rs/pyproject.toml

.PHONY: help demo system-deps venv wheel boombox test test-rust test-python test-dds bench lint fmt clean dataset sim-report detector-report probe models paper-models results

help: ## List the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  make %-12s %s\n", $$1, $$2}'

# Live capture (cpal on ALSA) builds against libasound2-dev, and tests/test_hardware.py renders with openscad and
# rsvg-convert (librsvg2-bin); installed here when run as root.
system-deps: ## Install the system packages the build and tests need (libasound2-dev, pkg-config, openscad, librsvg2-bin; apt-get, as root)
	@if ! pkg-config --exists alsa 2>/dev/null || ! command -v openscad >/dev/null || ! command -v rsvg-convert >/dev/null; then \
		if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
			echo "installing libasound2-dev, pkg-config, openscad and librsvg2-bin (live capture builds against ALSA; tests/test_hardware.py renders with openscad and rsvg-convert)"; \
			DEBIAN_FRONTEND=noninteractive apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libasound2-dev pkg-config openscad librsvg2-bin >/dev/null; \
		elif ! pkg-config --exists alsa 2>/dev/null; then echo "live capture needs ALSA's headers: install libasound2-dev and pkg-config (e.g. sudo apt-get install libasound2-dev pkg-config)"; exit 1; \
		else echo "tests/test_hardware.py needs openscad and rsvg-convert: install them (e.g. sudo apt-get install openscad librsvg2-bin)"; fi; \
	fi

demo: system-deps ## Build boomboxd and run the shipped model on ten simulated drops of its held-out day (table on stdout; out/demo/grid.png, PNGs and MCAP)
	@command -v cargo >/dev/null || { echo "cargo is needed (https://rustup.rs)"; exit 1; }
	cargo build --release -q -p boomboxd
	mkdir -p out/demo
	@if ls models/boombox_*.onnx >/dev/null 2>&1; then model="--model models"; else model=""; \
		echo "models/ holds no trained bundle (make models trains one): drops, events and truth only"; fi; \
	set -x; target/release/boomboxd run --source sim:0:19 --drops 10 $$model --log out/demo/demo.mcap --png out/demo/png --grid out/demo/grid.png --table
	@echo "MCAP log: out/demo/demo.mcap (open it in Foxglove); the run's picture: out/demo/grid.png; per-event images: out/demo/png"

# Two stages: the light one is all `cargo test` needs (no torch); the full one adds the rest.
$(VENV)/.light: python/requirements-rust-tests.txt
	@command -v python3 >/dev/null || { echo "python3 is needed (3.10 or newer)"; exit 1; }
	@command -v cargo >/dev/null || { echo "cargo is needed (https://rustup.rs)"; exit 1; }
	python3 -m venv $(VENV)
	$(PIP) install --quiet --upgrade pip
	$(PIP) install --quiet --progress-bar off -r python/requirements-rust-tests.txt
	touch $@

$(VENV)/.installed: $(VENV)/.light python/requirements-dev.txt
	$(PIP) install --quiet --progress-bar off -r python/requirements-dev.txt
	touch $@

venv: $(VENV)/.installed ## Create the Python venv with everything the tests need

$(VENV)/.wheel: $(VENV)/.installed $(WHEEL_SRC)
	VIRTUAL_ENV=$(abspath $(VENV)) $(VENV)/bin/maturin develop --quiet --release -m python/boombox_rs/Cargo.toml
	touch $@

wheel: $(VENV)/.wheel ## Build the boombox_rs wheel into the venv

# The training package, editable, on top of the wheel (its dependencies come from requirements-dev.txt).
$(VENV)/.boombox: $(VENV)/.wheel python/boombox/pyproject.toml
	$(PIP) install --quiet --no-deps --no-build-isolation -e python/boombox
	touch $@

boombox: $(VENV)/.boombox ## Install the training package `boombox` (and its command) into the venv

test-rust: system-deps $(VENV)/.light ## cargo test for the whole workspace (needs no torch)
	BOOMBOX_PYTHON=$(abspath $(PY)) cargo test --workspace --exclude boombox_rs

test-python: system-deps boombox ## pytest: parity with librosa/torchaudio, bindings, the training package, examples (it builds boomboxd, so ALSA first)
	$(PY) -m pytest -q python/boombox_rs/tests python/boombox/tests tests

test-dds: system-deps $(VENV)/.light ## The ROS 2 topics over DDS (boomboxd's optional feature `dds`: ros2-client/RustDDS; UDP multicast on the host)
	cargo test -p boomboxd --features dds --test dds

test: test-python test-rust ## Set up and run every test (pytest first: it installs the training package the service tests export a pose bundle with)

bench: system-deps boombox ## criterion benches, the Python feature benchmark (ratios vs librosa/torchaudio), training throughput, boomboxd's tract against onnxruntime (the shipped pose bundle)
	cargo bench -p boombox_dsp -- --warm-up-time 1 --measurement-time 3
	$(PY) python/boombox_rs/benches/bench_features.py
	cargo bench -p boombox_sim -- --warm-up-time 1 --measurement-time 3
	cargo run --release -q -p boombox_sim_cli -- bench
	$(PY) python/boombox/benches/bench_train.py --drops 1260
	$(PY) crates/boomboxd/benches/bench_service.py $(if $(wildcard models/boombox_pose.onnx),--model models)

lint: system-deps boombox ## rustfmt, clippy (warnings denied), ruff, mypy stubtest
	cargo fmt --all -- --check
	cargo clippy --workspace --all-targets -- -D warnings
	$(VENV)/bin/ruff check python tests examples crates
	$(VENV)/bin/ruff format --check python tests examples crates
	$(VENV)/bin/python -m mypy --config-file python/boombox/pyproject.toml python/boombox/src/boombox
	$(VENV)/bin/python -m mypy.stubtest boombox_rs --allowlist python/boombox_rs/stubtest-allowlist.txt

models: boombox ## Train the shipped pose model of box 0 (40 simulated days, day 19 held out): simulate, train, evaluate, export to models/
	bash models/reproduce.sh out/models $(or $(MEMBERS),1) $(or $(EPOCHS),40) $(or $(DAYS),40)

paper-models: boombox ## Train the paper's RGB and depth networks (150 epochs: an accelerator's job) into out/paper/bundles
	bash models/reproduce_paper.sh out/paper $(or $(RGB_EPOCHS),150) $(or $(DEPTH_EPOCHS),150)

results: boombox ## The results page docs/results: the paper's protocol on box 0 (3 seeds, 2 splits, baselines, variants, ablations) and the unseen boxes (boombox experiment, transfer, report)
	bash docs/results/reproduce.sh out/results $(or $(EPOCHS),10)

dataset: ## Simulate the default data set (5 sessions x 315 drops) into out/dataset
	cargo run --release -q -p boombox_sim_cli -- dataset --out out/dataset

sim-report: wheel ## Figures and numbers of the simulator's realism report (crates/boombox_sim/docs)
	$(PY) crates/boombox_sim/docs/make_report.py

probe: boombox ## Learnability probe: ridge and a small CNN on 4 simulated days, scored on a 5th (pose, localization, yaw, shape)
	$(PY) python/boombox/benches/probe.py --json out/probe/probe.json

detector-report: wheel ## How well the event detector finds simulated drops in hum and silence (crates/boombox_dsp/docs)
	$(PY) crates/boombox_dsp/docs/eval_detector.py

fmt: ## Format Rust and Python sources
	cargo fmt --all
	$(VENV)/bin/ruff format python tests examples crates

clean: ## Remove build outputs and the venv
	cargo clean
	rm -rf $(VENV)
