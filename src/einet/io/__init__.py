"""Atomic file writing: every artefact appears complete or not at all."""

from .atomic import atomic_path, write_bytes, write_json

__all__ = ["atomic_path", "write_bytes", "write_json"]
