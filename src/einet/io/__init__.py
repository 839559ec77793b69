"""Atomic file writing (every artefact appears complete or not at all), and reading it back with errors that
name the file."""

from .atomic import atomic_path, read_json, write_bytes, write_json
from .folders import artefact_kind, check_output, writer_lock

__all__ = ["artefact_kind", "atomic_path", "check_output", "read_json", "write_bytes", "write_json", "writer_lock"]
