"""Camera images as model input: float, ImageNet-normalised, channels first."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from PIL import Image

from ..nuscenes import read_image
from ..spec import IMAGENET_MEAN, IMAGENET_STD, ImageSize


def _lookup_table() -> np.ndarray:
    """(3, 256) float32: (v / 255 - mean) / std of every 8-bit value v, per channel."""
    mean = np.asarray(IMAGENET_MEAN, np.float32)[:, None]
    std = np.asarray(IMAGENET_STD, np.float32)[:, None]
    return (np.arange(256, dtype=np.float32)[None] / np.float32(255) - mean) / std


LOOKUP = _lookup_table()


def normalise_images(rgb: np.ndarray) -> torch.Tensor:
    """(..., H, W, 3) uint8 RGB -> (..., 3, H, W) float32, (x / 255 - mean) / std.

    A table lookup per channel: one pass that writes the channels-first result, several times cheaper than
    the arithmetic (it is most of a loading worker's time at 640 x 352), and the same bits in any process
    and with any thread count (torch's element-wise arithmetic is not: its vectorised and scalar loops split
    a tensor differently with more threads, and a worker runs one)."""
    chw = np.ascontiguousarray(np.moveaxis(np.asarray(rgb), -1, -3))  # uint8: the cheap copy
    out = np.empty(chw.shape, np.float32)
    for c in range(3):
        np.take(LOOKUP[c], chw[..., c, :, :], out=out[..., c, :, :], mode="clip")  # uint8 is always in range
    return torch.from_numpy(out)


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
