# fltrack: the two commands of the README are `make demo` and `make test`.
# Everything is installed into a local virtual environment (.venv) from PyPI.

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.fltrack-installed

.PHONY: demo test unit lint build bench convergence verify system-deps clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[test]'
	touch $(STAMP)

# FMI 2.0 FMUs, their FMI 3.0 variants (fmus/fmi3/), the C plant (needs gcc) and the
# compiled plant (fmus/compiled/, generated from the core: needs casadi and gcc)
build: $(STAMP) system-deps
	$(BIN)/fltrack build

# The paper's quadrotor, case (iii): results and plots in results/case_iii/
demo: build
	$(BIN)/fltrack run case_iii --out results/case_iii

# libtbb12 (libcosimpy, ecospy), valgrind, gcc: from apt when missing and possible
system-deps:
	@scripts/install-system-deps

test: build
	$(BIN)/python -m pytest

# the fast loop: unit tests of the cores, the contract and the pure helpers (no FMU is built)
unit: $(STAMP)
	$(BIN)/python -m pytest -q -m unit

# pyflakes-level lint of everything (ruff; rules in pyproject.toml)
lint: $(STAMP)
	$(BIN)/ruff check .

bench: build
	$(BIN)/python benchmarks/bench_paper_run.py
	$(BIN)/python benchmarks/bench_formation.py
	$(BIN)/python benchmarks/bench_adaptive.py
	$(BIN)/python benchmarks/bench_verify.py
	$(BIN)/python benchmarks/bench_swaps.py
	$(BIN)/python benchmarks/bench_compiled.py
	$(BIN)/python benchmarks/bench_compiled_loop.py

verify: build
	$(BIN)/fltrack verify case_iii --out results/case_iii-verify

convergence: build
	$(BIN)/fltrack convergence case_iii --out results/case_iii-convergence

clean:
	rm -rf $(VENV) results fmus/*.fmu fmus/fmi3 fmus/compiled
