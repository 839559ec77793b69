"""The synthetic world: a procedural city per nuScenes location, driven and sensed, written as nuScenes."""

from .generate import generate, plan_world
from .presets import PRESETS, WorldPreset, get_preset

__all__ = ["generate", "plan_world", "PRESETS", "WorldPreset", "get_preset"]
