# grainsph: the two user commands are `make demo` and `make test`.
SHELL := /bin/bash
CARGO ?= cargo
BIN := target/release/grainsph
APT_PKGS := libhdf5-dev pkg-config liggghts lammps
OUT ?= out

.PHONY: deps build test demo bench dem-data samples fmt clippy calibrate

# Install the system packages the build and the tests need, only when missing.
deps:
	@missing=""; for p in $(APT_PKGS); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "installing:$$missing"; \
	  if [ "$$(id -u)" = 0 ]; then SUDO=""; else SUDO=sudo; fi; \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq --no-install-recommends $$missing; \
	fi

build: deps
	$(CARGO) build --release

test: deps
	$(CARGO) fmt --check
	$(CARGO) clippy --release --all-targets -- -D warnings
	$(CARGO) test --release

bench: build
	$(BIN) bench

demo: build
	@echo "demo: see README"

# Regenerate the DEM calibration set (LIGGGHTS + LAMMPS, serial, ~25 min CPU); see dem-data/README.md.
dem-data: deps
	dem-data/run_all.sh

# Ingest every shipped DEM run into the calibration samples (seconds).
samples: build
	$(BIN) ingest dem-data/runs/* -o dem-data/samples.csv > dem-data/samples.summary.txt
	@head -1 dem-data/samples.summary.txt

# Refit the shipped law from dem-data/samples.csv (seconds): law, report and plots in calibration/.
calibrate: build
	$(BIN) fit calibration/glass-200um.toml -o calibration/glass-200um.json
