"""The model registry: `create_model(name, **overrides)` builds any registered model without downloading.

Modelled on timm's `@register_model`: a model module decorates a factory function; the registry maps the
name to it. Every model is a `PlaceModel` (base.py): it takes a batch dict, returns {"descriptor": (B, D),
...} of the declared `descriptor_norm`, and declares the batch keys it reads in `required_inputs`, so one
loader feeds every model.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

from ..errors import EINetError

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
    return bool(model_class(name).presets)


def model_class(name: str) -> type:
    """The class a registered factory builds (from its return annotation), to read the model's metadata
    (`modality`, `training_free()`, `required_inputs`) without building it."""
    import typing

    return typing.get_type_hints(_factory(name))["return"]


def config_fields(name: str) -> tuple[str, ...]:
    """The fields of model `name`'s config dataclass (what `create_model` overrides may set); () without one."""
    import dataclasses
    import typing

    cfg = typing.get_type_hints(model_class(name).__init__).get("cfg")
    return tuple(f.name for f in dataclasses.fields(cfg)) if cfg is not None else ()


def training_free_models() -> list[str]:
    """The training-free descriptors, in the order they were registered."""
    _import_all()
    return [name for name in _REGISTRY if model_class(name).training_free()]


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
    """The registered model `name`, built with `overrides` (`preset=` and config fields); EINetError naming
    the model, preset or key that is wrong."""
    factory = _factory(name)
    check_preset(name, overrides.get("preset"))
    try:
        return factory(**overrides)
    except TypeError as err:  # an unknown keyword
        raise EINetError(f"model {name!r}: {err}") from None


def random_init(name: str) -> dict:
    """The override that skips a model's ImageNet initialisation: for timing, summaries and models whose
    weights a checkpoint replaces (none for models without an ImageNet encoder)."""
    return {"pretrained": False} if model_class(name).pretrainable else {}


def pretrained_override(name: str, choice: str | None) -> dict:
    """`--pretrained imagenet|none|PATH` as model `name`'s override ({} for None: the preset's default)."""
    if choice is None:
        return {}
    if not model_class(name).pretrainable:
        if choice == "none":
            return {}
        raise EINetError(f"model {name!r} has no ImageNet image encoder; --pretrained {choice} does not apply to it")
    return {"pretrained": {"imagenet": True, "none": False}.get(choice, choice)}


def check_preset(name: str, preset: str | None) -> None:
    """EINetError unless model `name` takes `preset` (None: no preset given)."""
    presets = model_class(name).presets
    if preset is not None and preset not in presets:
        raise EINetError(f"model {name!r} has presets {', '.join(presets)}, not {preset!r}" if presets else
                         f"model {name!r} is training-free and has no presets; leave out the preset")


def _factory(name: str) -> Callable:
    _import_all()
    if name not in _REGISTRY:
        raise EINetError(f"unknown model {name!r}; registered: {', '.join(sorted(_REGISTRY))}")
    return _REGISTRY[name]


def _import_all() -> None:
    from . import baselines, einet, handcrafted  # noqa: F401  (register on import)
