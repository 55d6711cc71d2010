# streetloc: `make run` sets up and runs the pipeline, `make test` sets up and runs the tests.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# Test processes (pytest-xdist): one a core of the 2-core machines CI runs on.
TEST_WORKERS ?= 2
export PATH := $(abspath $(BIN)):$(PATH)
export DVC_NO_ANALYTICS := 1
export OMP_NUM_THREADS := 1
export MKL_NUM_THREADS := 1
export OPENBLAS_NUM_THREADS := 1

.PHONY: setup run test lint bench scale clean

setup: $(STAMP)

$(STAMP): requirements.txt pyproject.toml
	@bash scripts/system_deps.sh
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r requirements.txt
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation -e .
	$(BIN)/python -c "import open3d, pybullet, torch, cv2, sklearn"
	touch $(STAMP)

run: setup
	$(BIN)/dvc repro

test: setup
	$(BIN)/python -m pytest -n $(TEST_WORKERS)

lint: setup
	$(BIN)/ruff check streetloc stages tests benchmarks scripts

bench: setup
	$(BIN)/python benchmarks/bench_simulate.py

scale: setup
	$(BIN)/dvc repro scale/dvc.yaml

clean:
	rm -rf $(VENV)
