"""Camera images as model input: float, ImageNet-normalised, channels first."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from PIL import Image

from ..nuscenes import read_image
from ..spec import ImageSize

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


def normalise_images(rgb: np.ndarray) -> torch.Tensor:
    """(..., H, W, 3) uint8 RGB -> (..., 3, H, W) float32, (x / 255 - mean) / std."""
    x = torch.from_numpy(np.ascontiguousarray(rgb)).movedim(-1, -3).float() / 255.0
    mean = torch.tensor(IMAGENET_MEAN).view(3, 1, 1)
    std = torch.tensor(IMAGENET_STD).view(3, 1, 1)
    return (x - mean) / std


def working_images(paths: list[Path], size: ImageSize) -> torch.Tensor:
    """The six views' JPEGs -> (6, 3, h, w) ImageNet-normalised at `size`: each decoded at the smallest DCT
    scale still at least `size`, then resized once (bilinear)."""
    wh = (size.width, size.height)
    return normalise_images(np.stack([resized(read_image(p, at_least=wh), size) for p in paths]))


def resized(rgb: np.ndarray, size: ImageSize) -> np.ndarray:
    """(H, W, 3) uint8 -> (h, w, 3) uint8 at `size`, bilinear (a no-op at that size already)."""
    if rgb.shape[:2] == (size.height, size.width):
        return rgb
    return np.asarray(Image.fromarray(rgb).resize((size.width, size.height), Image.BILINEAR))
