"""The polar grid of a scan seen from above (Scan Context's): rings of horizontal distance x sectors of azimuth."""

from __future__ import annotations

import math

import torch

SENSOR_HEIGHT = 1.84  # metres of nuScenes' roof LiDAR above the ground: heights in a polar grid are above the ground


def polar_cells(x: torch.Tensor, y: torch.Tensor, rings: int, sectors: int, max_range: float,
                min_range: float = 2.0) -> tuple[torch.Tensor, torch.Tensor]:
    """Points' horizontal coordinates in the LiDAR frame -> the flat cell index ring * sectors + sector of
    each, and whether it lies between min_range and max_range (the vehicle's own returns and the far ones
    are left out)."""
    distance = torch.sqrt(x * x + y * y)
    keep = (distance > min_range) & (distance < max_range)
    ring = (distance / max_range * rings).long().clamp(0, rings - 1)
    sector = ((torch.atan2(y, x) + math.pi) / (2 * math.pi) * sectors).long().clamp(0, sectors - 1)
    return ring * sectors + sector, keep
