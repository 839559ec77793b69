"""Shared fixtures: synthetic worlds generated once per test session."""

from __future__ import annotations

import contextlib
import os

import pytest
import torch

from einet.synth import generate

# Frames are read in the calling process unless a test asks for workers: the suite's loaders read a few
# dozen small frames each, where starting a loading process costs more than it saves. The tests of the
# pipeline, of resume and of DDP name their workers.
os.environ.setdefault("EINET_WORKERS", "0")

# The seeds and torch thread counts on which every test that trains must keep its margin (the slow
# `..._on_any_seed_and_thread_count` tests): a margin that holds for one seed's or one float order's run
# only is a tuned number, not a property of the training.
MARGIN_SEEDS = tuple(range(5))
MARGIN_THREADS = (1, 2)


@contextlib.contextmanager
def torch_threads(n: int):
    """Run the block with `n` torch threads (intra-op), then restore the count."""
    old = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(old)


# A small variant of the tiny preset for tests that need many worlds or mutate tables.
MICRO = dict(logs_per_location=(3,), scenes_per_location=(3,), image_width=64, image_height=36)


def import_benchmark(name: str):
    """A script of benchmarks/ as a module (they are not a package)."""
    import importlib
    import sys
    from pathlib import Path

    folder = str(Path(__file__).resolve().parents[1] / "benchmarks")
    sys.path.insert(0, folder)
    try:
        return importlib.import_module(name)
    finally:
        sys.path.remove(folder)


@pytest.fixture(scope="session")
def tiny_world(tmp_path_factory):
    """The `tiny` preset (one location, 12 scenes, 480 keyframes), rendered once per session."""
    root = tmp_path_factory.mktemp("tiny")
    generate(root, "tiny", seed=0, workers=2, progress=False)
    return root


@pytest.fixture(scope="session")
def micro_world(tmp_path_factory):
    root = tmp_path_factory.mktemp("micro")
    generate(root, "tiny", seed=3, workers=1, progress=False, **MICRO)
    return root


@pytest.fixture(scope="session")
def micro_split(micro_world, tmp_path_factory):
    """The micro world's supervised split (paper protocol) of boston-seaport."""
    from einet.cli import main

    out = tmp_path_factory.mktemp("micro-split") / "s"
    assert main(["benchmark", "build", "--dataroot", str(micro_world), "--locations", "boston-seaport",
                 "--out", str(out)]) == 0
    return out


@pytest.fixture()
def micro_tables(tmp_path_factory):
    """A fresh metadata-only micro world whose tables a test may corrupt."""
    root = tmp_path_factory.mktemp("tables")
    generate(root, "tiny", seed=3, metadata_only=True, progress=False, **MICRO)
    return root


@pytest.fixture(scope="session")
def tables_world(tmp_path_factory):
    """The tiny preset's tables only (no sensor files): enough for every split builder test."""
    root = tmp_path_factory.mktemp("tiny-tables")
    generate(root, "tiny", seed=0, metadata_only=True, progress=False)
    return root


# EINet's image size for the training caches the tests make (96 x 64; the cpu preset reads 64 x 32).
AT_TEST_CACHE = dict(image_height=64, image_width=96, cvt_grid=(2, 3))
# Tiny EINet at 96 x 64 so that tests can train it for tens of steps on a CPU.
SMALLER_EINET = dict(**AT_TEST_CACHE, column_pool=8, pseudo_range_height=32, encoder="resnet10_half",
                     decoder_channels=(4, 8, 16, 32, 64))  # the cpu preset's encoder


@pytest.fixture(scope="session")
def tiny_train_inputs(tiny_world, tmp_path_factory):
    """(world, supervised/paper split, cache at 96 x 64) of the tiny world, for training tests."""
    from einet.cli import main

    root = tmp_path_factory.mktemp("tiny-train")
    assert main(["benchmark", "build", "--dataroot", str(tiny_world), "--locations", "boston-seaport",
                 "--out", str(root / "split")]) == 0
    assert main(["preprocess", "--dataroot", str(tiny_world), "--split", str(root / "split"), "--out",
                 str(root / "cache"), "--image-size", "96x64", "--workers", "2", "--quiet"]) == 0
    return tiny_world, root / "split", root / "cache"


def train_tiny_ot(inputs, out) -> None:
    """A one-step OT run (tiny preset) of `inputs` = tiny_train_inputs into `out`, through the CLI."""
    from einet.cli import main

    world, split, cache = inputs
    assert main(["train", "--dataroot", str(world), "--split", str(split), "--cache", str(cache), "--model", "ot",
                 "--preset", "tiny", "--epochs", "1", "--steps-per-epoch", "1", "--no-validate", "--quiet",
                 "--out", str(out)]) == 0
