"""Batches for models: batch dicts with the keys listed in docs/architecture.md."""

from .raw import frame_batch
from .tuples import FrameLoader, check_same_data, training_tuples

__all__ = ["frame_batch", "FrameLoader", "check_same_data", "training_tuples"]
