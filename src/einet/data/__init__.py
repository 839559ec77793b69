"""Batches for models: batch dicts with the keys of shared/DESIGN.md §2."""

from .raw import frame_batch

__all__ = ["frame_batch"]
