# grainsph: the two user commands are `make demo` and `make test`.
SHELL := /bin/bash
CARGO ?= cargo
BIN := target/release/grainsph
APT_PKGS := libhdf5-dev pkg-config liggghts lammps
OUT ?= out

.PHONY: deps build test demo bench dem-data samples fmt clippy calibrate fuzz

VTK_VERSION = 9.7.2
VTK_PY = target/vtk-venv/bin/python

# Install the system packages the build and the tests need, only when missing.
deps:
	@missing=""; for p in $(APT_PKGS); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "installing:$$missing"; \
	  if [ "$$(id -u)" = 0 ]; then SUDO=""; else SUDO=sudo; fi; \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq --no-install-recommends $$missing; \
	fi
	@# VTK's XDMF reader (ParaView's) for tests/xdmf_vtk.rs, from PyPI into a venv under target/.
	@$(VTK_PY) -c "import vtkmodules.vtkIOXdmf2" 2>/dev/null || { \
	  echo "installing vtk $(VTK_VERSION) into target/vtk-venv"; \
	  python3 -m venv target/vtk-venv && target/vtk-venv/bin/pip install -q --disable-pip-version-check vtk==$(VTK_VERSION); }

build: deps
	$(CARGO) build --release

test: deps
	$(CARGO) fmt --check
	$(CARGO) clippy --release --all-targets -- -D warnings
	RUSTDOCFLAGS="-D warnings" $(CARGO) doc --no-deps
	$(CARGO) test --release

# Long fuzz run of every parser (README "Reliability"): FUZZ_CASES mutated inputs per parser,
# a random seed unless PROPTEST_RNG_SEED is set; prints the time per target.
FUZZ_CASES ?= 3000
FUZZ_TARGETS = atom_dump local_dump_and_ingest time_series deck samples_csv law_file scene_toml checkpoint
fuzz: deps
	$(CARGO) test --release --test fuzz_parsers --no-run
	@for t in $(FUZZ_TARGETS); do \
	  s=$$(date +%s%N); \
	  PROPTEST_CASES=$(FUZZ_CASES) $(CARGO) test -q --release --test fuzz_parsers fuzz_$$t -- --exact || exit 1; \
	  echo "fuzz_$$t: $(FUZZ_CASES) cases, no crash, $$(( ($$(date +%s%N) - s) / 1000000 )) ms"; \
	done

# Benchmarks (figures in the README): SPH stepping, DEM ingest speed, calibration time, law cost.
bench: build
	$(BIN) bench
	$(BIN) bench-ingest dem-data/runs/ps60_r200/atoms.dump.gz
	$(BIN) bench-fit --sizes 10000,100000
	$(BIN) bench-law
	$(BIN) bench-air

# The main job on the shipped defaults: DEM runs -> samples -> fitted law -> predictions ->
# hopper (with and without air) and pile previews with that law -> figures and summaries.
DEMO := $(OUT)/demo
LAW := $(DEMO)/glass-200um.json
MUI := $(DEMO)/glass-200um-mu-i.json
HEAP_SET := --set 'resolution.h0="3 mm"'
demo: build
	@mkdir -p $(DEMO)
	$(BIN) ingest dem-data/runs/* -o $(DEMO)/samples.csv | head -1
	$(BIN) ingest dem-data/runs/* -o $(DEMO)/samples.h5 --quiet
	cp calibration/glass-200um.toml $(DEMO)/glass-200um.toml
	sed -i 's#"../dem-data/samples.csv"#"samples.csv"#' $(DEMO)/glass-200um.toml
	$(BIN) fit $(DEMO)/glass-200um.toml -o $(LAW)
	$(BIN) predict --law $(LAW) $(DEMO)/samples.csv -o $(DEMO)/predicted.csv
	$(BIN) run examples/hopper-preview.toml --law $(LAW) -o $(DEMO)/hopper-preview
	$(BIN) run examples/hopper-air-preview.toml --law $(LAW) -o $(DEMO)/hopper-air-preview
	$(BIN) run examples/pile-preview.toml --law $(LAW) -o $(DEMO)/pile-preview
	$(BIN) compare $(DEMO)/hopper-preview $(DEMO)/hopper-air-preview -o $(DEMO)/hopper-air-vs-no-air.png \
	  --title "hopper preview: no air (top), air at 1 atm (bottom)"
	cp calibration/glass-200um-mu-i.toml $(DEMO)/glass-200um-mu-i.toml
	sed -i 's#"../dem-data/samples.csv"#"samples.csv"#' $(DEMO)/glass-200um-mu-i.toml
	$(BIN) fit $(DEMO)/glass-200um-mu-i.toml -o $(MUI)
	$(BIN) run examples/heap-2d.toml --law $(LAW) $(HEAP_SET) -o $(DEMO)/heap-yuu-umekage
	$(BIN) run examples/heap-2d.toml --law $(MUI) $(HEAP_SET) -o $(DEMO)/heap-mu-i
	$(CARGO) run --release --quiet --example heap_overlay -- $(DEMO)/heap-dem-vs-sph.png \
	  "DEM s1=dem-data/heap/results/heap_s1/profile.csv" "DEM s2=dem-data/heap/results/heap_s2/profile.csv" \
	  "SPH Yuu-Umekage=$(DEMO)/heap-yuu-umekage/heap-block-profile.csv" \
	  "SPH mu(I)=$(DEMO)/heap-mu-i/heap-block-profile.csv"
	@echo
	@echo "demo outputs in $(DEMO)/:"
	@echo "  samples.csv, samples.h5     calibration samples from dem-data/runs"
	@echo "  glass-200um.json            fitted law (compare calibration/glass-200um.json)"
	@echo "  glass-200um.report.json     fit statistics; plots in glass-200um-plots/"
	@echo "  predicted.csv               DEM stress next to the law's prediction"
	@for r in hopper-preview hopper-air-preview pile-preview; do \
	  echo "  $$r/summary.json"; ls $(DEMO)/$$r/*.png | sed 's#^#    #'; done
	@echo "  hopper-air-vs-no-air.png    Fig. 4 style, side by side"
	@echo "  glass-200um-mu-i.json       the mu(I) comparator fitted from the same samples"
	@echo "  heap-yuu-umekage/, heap-mu-i/  released block in the DEM heap's geometry (h0 3 mm)"
	@echo "  heap-dem-vs-sph.png         heap profiles, DEM (dem-data/heap) against both laws"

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
	$(BIN) fit calibration/glass-200um-monotonic.toml -o calibration/glass-200um-monotonic.json
	$(BIN) fit calibration/glass-200um-lode.toml -o calibration/glass-200um-lode.json
	$(BIN) fit calibration/glass-200um-mu-i.toml -o calibration/glass-200um-mu-i.json
