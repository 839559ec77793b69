"""Surface materials: albedo with a procedural facade pattern, and LiDAR reflectivity.

A material's pattern is evaluated at the hit point, so cameras and LiDAR see one consistent world.
Trees change colour with the season (day of year), which is one of the appearance changes across logs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# Distinct, saturated facade palette so facades can tell otherwise identical blocks apart.
_FACADE_PALETTE = np.array([
    (0.80, 0.30, 0.25), (0.25, 0.45, 0.80), (0.85, 0.75, 0.30), (0.30, 0.65, 0.35), (0.70, 0.40, 0.70),
    (0.90, 0.55, 0.20), (0.35, 0.70, 0.75), (0.60, 0.50, 0.40), (0.85, 0.85, 0.80), (0.40, 0.30, 0.55),
])


@dataclass
class Material:
    albedo: tuple[float, float, float]
    intensity: float  # LiDAR reflectivity, 0..1
    kind: str = "facade"
    window_albedo: tuple[float, float, float] = (0.15, 0.18, 0.22)
    window_spacing: float = 0.0  # 0: no windows
    floor_height: float = 3.2
    stripe: float = 0.0  # amplitude of horizontal banding

    @staticmethod
    def facade(rng: np.random.Generator, uniform: bool = False) -> Material:
        if uniform:
            return Material((0.62, 0.62, 0.60), 0.45, window_spacing=3.0, floor_height=3.2)
        base = _FACADE_PALETTE[rng.integers(len(_FACADE_PALETTE))] * rng.uniform(0.75, 1.1)
        return Material(tuple(np.clip(base, 0, 1)), float(rng.uniform(0.3, 0.7)),
                        window_albedo=tuple(rng.uniform(0.05, 0.35, 3)),
                        window_spacing=float(rng.choice([0.0, 2.2, 3.0, 4.5])),
                        floor_height=float(rng.uniform(2.8, 4.0)), stripe=float(rng.choice([0.0, 0.25])))

    @staticmethod
    def plain(albedo, intensity: float, kind: str) -> Material:
        return Material(tuple(albedo), intensity, kind=kind)


@dataclass
class MaterialBank:
    """All materials of a city; triangles refer to them by index. Index 0 is the procedural ground."""

    items: list[Material] = field(default_factory=lambda: [Material((0.3, 0.3, 0.3), 0.1, kind="ground")])

    def add(self, material: Material) -> int:
        self.items.append(material)
        return len(self.items) - 1

    def arrays(self):
        """Per-material arrays for vectorised shading."""
        it = self.items
        return dict(
            albedo=np.array([m.albedo for m in it]), window=np.array([m.window_albedo for m in it]),
            spacing=np.array([m.window_spacing for m in it]), floor=np.array([m.floor_height for m in it]),
            stripe=np.array([m.stripe for m in it]), intensity=np.array([m.intensity for m in it]),
            is_tree=np.array([m.kind == "tree" for m in it]), is_car=np.array([m.kind == "car" for m in it]),
        )


def season_tint(day_of_year: float) -> np.ndarray:
    """Multiplier of tree albedo through the year: green in summer, orange in autumn, brown in winter."""
    phase = np.cos(2 * np.pi * (day_of_year - 200) / 365)  # +1 mid-July, -1 mid-January
    summer, autumn = np.array([0.9, 1.2, 0.8]), np.array([2.2, 1.1, 0.5])
    w = (1 - phase) / 2
    return summer * (1 - w) + autumn * w
