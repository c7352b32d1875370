# fltrack: the two commands of the README are `make demo` and `make test`.
# Everything is installed into a local virtual environment (.venv) from PyPI.

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
PIP    := $(BIN)/python -m pip install --quiet --disable-pip-version-check
# what the demo needs (fltrack and its run-time dependencies) ...
STAMP  := $(VENV)/.fltrack-installed
# ... and what the tests need besides (the [test] extras: pytest, ruff, casadi, the other tools)
TEST_STAMP := $(VENV)/.fltrack-test-installed

.PHONY: demo test unit lint build bench bench-table convergence verify system-deps clean

$(STAMP): pyproject.toml setup.py
	$(PYTHON) -m venv $(VENV)
	$(PIP) -e .
	touch $(STAMP)

$(TEST_STAMP): $(STAMP)
	$(PIP) -e '.[test]'
	touch $(TEST_STAMP)

# FMI 2.0 FMUs, their FMI 3.0 variants (fmus/fmi3/), the C plant (needs gcc) and the
# compiled blocks (FMI 2.0 in fmus/compiled/, FMI 3.0 in fmus/compiled/fmi3/, generated from
# the cores: need casadi and gcc)
build: $(TEST_STAMP) system-deps
	$(BIN)/fltrack build

# The paper's quadrotor, case (iii): results and plots in results/case_iii/.  Needs only
# fltrack's run-time dependencies and the FMI 2.0 FMUs (no test tools, no apt step);
# --force: a second `make demo` replaces the first one's results
demo: $(STAMP)
	$(BIN)/fltrack build --fmi2-only
	$(BIN)/fltrack run case_iii --out results/case_iii --force

# libtbb12 (libcosimpy, ecospy), valgrind, gcc, chromium, the cross compilers, wine, qemu:
# from apt when missing and possible; fmi-sim 0.7.0 (an outside FMI 2/3 simulator) from
# crates.io with cargo (libclang-dev from apt)
system-deps:
	@scripts/install-system-deps
	@scripts/install-fmi-sim

test: build
	$(BIN)/python -m pytest

# the fast loop: unit tests of the cores, the contract and the pure helpers (no FMU is built)
unit: $(TEST_STAMP)
	$(BIN)/python -m pytest -q -m unit

# pyflakes-level lint of everything (ruff; rules in pyproject.toml)
lint: $(TEST_STAMP)
	$(BIN)/ruff check .

# the side-by-side table first (docs/benchmarks.md), then each benchmark's own figures
bench: build
	$(BIN)/python benchmarks/bench_table.py
	$(BIN)/python benchmarks/bench_paper_run.py
	$(BIN)/python benchmarks/bench_formation.py
	$(BIN)/python benchmarks/bench_adaptive.py
	$(BIN)/python benchmarks/bench_verify.py
	$(BIN)/python benchmarks/bench_swaps.py
	$(BIN)/python benchmarks/bench_jacobians.py
	$(BIN)/python benchmarks/bench_compiled.py
	$(BIN)/python benchmarks/bench_compiled_loop.py
	$(BIN)/python benchmarks/bench_sweep_native.py

bench-table: build
	$(BIN)/python benchmarks/bench_table.py

verify: build
	$(BIN)/fltrack verify case_iii --out results/case_iii-verify

convergence: build
	$(BIN)/fltrack convergence case_iii --out results/case_iii-convergence

# fmus/compiled: the compiled FMI 2.0 FMUs and (fmus/compiled/fmi3/) the FMI 3.0 ones
clean:
	rm -rf $(VENV) results fmus/*.fmu fmus/fmi3 fmus/compiled
