"""Place-recognition models behind one registry (shared/DESIGN.md §5, §6)."""

from .registry import code_fingerprint, create_model, has_presets, list_models, register_model

__all__ = ["code_fingerprint", "create_model", "has_presets", "list_models", "register_model"]
