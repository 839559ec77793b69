"""Place-recognition models behind one registry (docs/architecture.md, docs/baselines.md)."""

from .registry import (
    check_preset,
    code_fingerprint,
    create_model,
    has_presets,
    list_models,
    model_class,
    register_model,
    training_free_models,
)

__all__ = ["check_preset", "code_fingerprint", "create_model", "has_presets", "list_models", "model_class",
           "register_model", "training_free_models"]
