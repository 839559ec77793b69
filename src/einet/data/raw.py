"""Batches straight from a dataroot's sensor files, without the preprocessing cache.

Used by training-free descriptors and quick looks; training reads the cache instead.
"""

from __future__ import annotations

import numpy as np
import torch

from ..nuscenes import Frame, NuScenesReader, read_image, read_lidar
from .images import normalise_images


def frame_batch(reader: NuScenesReader, frames: list[Frame], keys=("points", "images")) -> dict:
    """{"points": list of (N, 4) x, y, z, intensity tensors in the LiDAR frame,
        "images": (B, 6, 3, H, W) ImageNet-normalised, cameras in the clockwise order}."""
    batch = {}
    if "points" in keys:
        batch["points"] = [torch.from_numpy(read_lidar(reader.path(f.lidar))[:, :4]) for f in frames]
    if "images" in keys:
        rgb = np.stack([np.stack([read_image(reader.path(c)) for c in f.cameras]) for f in frames])
        batch["images"] = normalise_images(rgb)
    return batch
