"""NUSC-PR: the place-recognition benchmark on nuScenes (paper Alg. 1 and 2), and its metrics."""

from .build import build, build_splits
from .config import SplitConfig
from .files import load_manifest, load_set, training_tuples

__all__ = ["build", "build_splits", "SplitConfig", "load_manifest", "load_set", "training_tuples"]
