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
    # A size, count or pool of the preset (a positive integer) stays one; a margin stays non-negative.
    bad = [f"{k}={v!r}" for k, v in overrides.items()
           if (type(getattr(base, k)) is int and getattr(base, k) > 0 and not (type(v) is int and v > 0))
           or ("margin" in k and not (isinstance(v, int | float) and v >= 0))]
    if bad:
        raise EINetError(f"{model} config: {', '.join(bad)} out of range (sizes, counts and pools are positive "
                         "integers, margins >= 0)")
    return replace(base, **overrides)
