# Two entry points for a fresh machine (see README.md):
#   make demo   set up .venv and run the main job on the synthetic world
#   make test   set up .venv and run the test suite
# Setup is idempotent: .venv is only rebuilt when pyproject.toml changes.

PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup demo test test-all bench clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e ".[dev]"
	touch $(STAMP)

# Until `einet demo` exists: the most complete pipeline so far (world, NUSC-PR, cache, training-free baselines).
demo: $(STAMP)
	$(BIN)/einet synth --out data/synth-small --preset small
	$(BIN)/einet info --dataroot data/synth-small --version v1.0-trainval
	$(BIN)/einet benchmark build --dataroot data/synth-small --version v1.0-trainval --protocol strict \
		--out data/nusc-pr-strict
	$(BIN)/einet benchmark stats --split data/nusc-pr-strict --png data/nusc-pr-strict.png
	$(BIN)/einet preprocess --dataroot data/synth-small --version v1.0-trainval --split data/nusc-pr-strict \
		--out data/cache-strict
	$(BIN)/einet show --dataroot data/synth-small --version v1.0-trainval --token '#1700' --out data/frame.png
	$(BIN)/python benchmarks/world_difficulty.py --dataroot data/synth-small

test: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/python -m pytest -q

test-all: $(STAMP)
	$(BIN)/python -m pytest -q -m "slow or not slow"

bench: $(STAMP)
	$(BIN)/python benchmarks/run_all.py

clean:
	rm -rf $(VENV) data .pytest_cache
