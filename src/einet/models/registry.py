"""The model registry: `create_model(name, **overrides)` builds any registered model without downloading.

Modelled on timm's `@register_model`: a model module decorates a factory function; the registry maps the
name to it. Every model is a `PlaceModel` (base.py): it takes a batch dict, returns {"descriptor": (B, D),
...} of the declared `descriptor_norm`, and declares the batch keys it reads in `required_inputs`, so one
loader feeds every model.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

_REGISTRY: dict[str, Callable] = {}


def register_model(fn: Callable) -> Callable:
    name = fn.__name__
    if name in _REGISTRY:
        raise ValueError(f"model {name!r} is registered twice")
    _REGISTRY[name] = fn
    return fn


def list_models() -> list[str]:
    _import_all()
    return sorted(_REGISTRY)


def has_presets(name: str) -> bool:
    """Whether a model takes `preset=` (paper / tiny); training-free descriptors take none."""
    import inspect

    _import_all()
    return "preset" in inspect.signature(_REGISTRY[name]).parameters


@functools.cache  # the source does not change while the process runs
def code_fingerprint() -> str:
    """A hash of the source of every model module: scores saved with it are stale once any model changes."""
    import hashlib
    from pathlib import Path

    root = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()[:16]


def create_model(name: str, **overrides):
    _import_all()
    if name not in _REGISTRY:
        raise KeyError(f"unknown model {name!r}; registered: {sorted(_REGISTRY)}")
    return _REGISTRY[name](**overrides)


def _import_all() -> None:
    from . import baselines, einet, handcrafted  # noqa: F401  (register on import)
