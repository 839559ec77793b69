"""Shared fixtures: synthetic worlds generated once per test session."""

from __future__ import annotations

import pytest

from einet.synth import generate

# A small variant of the tiny preset for tests that need many worlds or mutate tables.
MICRO = dict(logs_per_location=(3,), scenes_per_location=(3,), image_width=64, image_height=36)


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
