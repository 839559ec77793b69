"""Place-recognition models behind one registry (docs/architecture.md, docs/baselines.md)."""

from .registry import (
    check_preset,
    code_fingerprint,
    config_fields,
    create_model,
    has_presets,
    list_models,
    model_class,
    pretrained_override,
    random_init,
    register_model,
    training_free_models,
)

__all__ = ["check_preset", "code_fingerprint", "config_fields", "create_model", "has_presets", "list_models",
           "model_class", "pretrained_override", "random_init", "register_model", "training_free_models"]
