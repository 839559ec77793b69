"""Batches straight from a dataroot's sensor files, without the preprocessing cache.

Used by training-free descriptors and quick looks; training reads the cache instead.
"""

from __future__ import annotations

import numpy as np
import torch

from ..models.handcrafted import IMAGENET_MEAN, IMAGENET_STD
from ..nuscenes import Frame, NuScenesReader, read_image, read_lidar


def frame_batch(reader: NuScenesReader, frames: list[Frame], keys=("points", "images")) -> dict:
    """{"points": list of (N, 4) x, y, z, intensity tensors in the LiDAR frame,
        "images": (B, 6, 3, H, W) ImageNet-normalised, cameras in the clockwise order}."""
    batch = {}
    if "points" in keys:
        batch["points"] = [torch.from_numpy(read_lidar(reader.path(f.lidar))[:, :4]) for f in frames]
    if "images" in keys:
        rgb = np.stack([np.stack([read_image(reader.path(c)) for c in f.cameras]) for f in frames])
        images = torch.from_numpy(rgb).permute(0, 1, 4, 2, 3).float() / 255.0
        mean = torch.tensor(IMAGENET_MEAN).view(1, 1, 3, 1, 1)
        std = torch.tensor(IMAGENET_STD).view(1, 1, 3, 1, 1)
        batch["images"] = (images - mean) / std
    return batch
