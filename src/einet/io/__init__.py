"""Atomic file writing (every artefact appears complete or not at all), and reading it back with errors that
name the file."""

from .atomic import atomic_path, read_json, write_bytes, write_json

__all__ = ["atomic_path", "read_json", "write_bytes", "write_json"]
