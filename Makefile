# Two entry points for a fresh machine (see README.md):
#   make demo   set up .venv and run the main job on the synthetic world
#   make test   set up .venv and run the test suite
#   make lock   refresh requirements.lock from pyproject.toml's ranges
#   make docs   draw the docs' figures of the studies from their committed results
# Setup is idempotent: .venv is only rebuilt when pyproject.toml or requirements.lock changes, and then from
# scratch, with exactly the lock's versions (hash-checked, nothing else resolved), so every machine runs the
# environment the numbers in the docs were measured in.

PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
LOCK := requirements.lock
PIP_TOOLS := pip-tools==7.7.0

.PHONY: setup lock demo test test-all bench docs clean

setup: $(STAMP)

$(STAMP): pyproject.toml $(LOCK)
	rm -rf $(VENV)
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --require-hashes --no-deps -r $(LOCK)
	$(BIN)/pip install --quiet --no-deps --no-build-isolation -e .
	$(BIN)/pip check
	touch $(STAMP)

# Every extra (dev, qdrant, export), hashes of every file of each pinned release, no index URLs (pip's own
# configuration says where packages come from). pip-tools runs in a throwaway venv of its own.
lock:
	rm -rf .venv-lock
	$(PYTHON) -m venv .venv-lock
	.venv-lock/bin/pip install --quiet $(PIP_TOOLS)
	.venv-lock/bin/pip-compile --quiet --all-extras --generate-hashes --allow-unsafe --strip-extras \
		--no-emit-index-url --no-emit-find-links --output-file $(LOCK) pyproject.toml
	rm -rf .venv-lock

# The main job: world, NUSC-PR, cache, training of OT / LCPR / EINet, Table I-style table (data/demo).
demo: $(STAMP)
	$(BIN)/einet demo --out data/demo

test: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/python -m pytest -q

test-all: $(STAMP)
	$(BIN)/python -m pytest -q -m "slow or not slow"

bench: $(STAMP)
	$(BIN)/python benchmarks/run_all.py

# The docs' figures of the studies, drawn from their committed results (docs/results/*.json): each figure
# exists once, in docs/.
docs: $(STAMP)
	$(BIN)/einet study figures --results docs/results --out docs

clean:
	rm -rf $(VENV) .venv-lock data .pytest_cache
