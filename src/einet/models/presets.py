"""One way to pick a model's preset config and apply overrides, with errors that name the bad key."""

from __future__ import annotations

from dataclasses import fields, replace

from ..errors import EINetError


def preset_config(model: str, presets: dict, preset: str, overrides: dict):
    if preset not in presets:
        raise EINetError(f"unknown {model} preset {preset!r}; choose one of {sorted(presets)}")
    base = presets[preset]
    unknown = sorted(set(overrides) - {f.name for f in fields(base)})
    if unknown:
        raise EINetError(f"unknown {model} config key(s) {unknown}")
    return replace(base, **overrides)
