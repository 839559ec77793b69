"""Readers of the sensor files: LiDAR sweeps (.pcd.bin) and camera images (JPEG)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

from ..errors import SensorFileError
from .schema import LIDAR_POINT_DIMS


def read_lidar(path: str | Path) -> np.ndarray:
    """(N, 5) float32 points x, y, z, intensity, ring of a nuScenes `.pcd.bin`, checked for size and finiteness."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise SensorFileError(f"{path}: cannot read LiDAR file: {err.strerror or err}") from None
    row_bytes = 4 * LIDAR_POINT_DIMS
    if len(raw) % row_bytes:
        raise SensorFileError(f"{path}: size {len(raw)} bytes is not a multiple of {row_bytes} "
                              f"({LIDAR_POINT_DIMS} float32 per point); the file is truncated or not a .pcd.bin")
    if not raw:
        raise SensorFileError(f"{path}: empty LiDAR file (0 bytes)")
    points = np.frombuffer(raw, dtype="<f4").reshape(-1, LIDAR_POINT_DIMS)
    bad = ~np.isfinite(points[:, :3]).all(axis=1)
    if bad.any():
        raise SensorFileError(f"{path}: {int(bad.sum())} point(s) with non-finite coordinates "
                              f"(first at row {int(np.argmax(bad))})")
    return points.copy()


def read_image(path: str | Path, at_least: tuple[int, int] | None = None) -> np.ndarray:
    """(H, W, 3) uint8 RGB of a camera image; SensorFileError names the file if missing or corrupt.

    With `at_least` (width, height), a JPEG is decoded at the smallest DCT scale (1/2, 1/4, 1/8) that keeps
    both sides at least that large: a 1600 x 900 view read for 640 x 352 decodes at 800 x 450, about a third
    of the full decode's time, and the resize that follows has a quarter of the pixels to read.
    """
    path = Path(path)
    try:
        with Image.open(path) as img:
            if at_least is not None:
                img.draft("RGB", at_least)
            # convert() copies even an RGB image: a whole frame's copy per camera for nothing
            return np.asarray(img if img.mode == "RGB" else img.convert("RGB"))
    except FileNotFoundError:
        raise SensorFileError(f"{path}: camera image not found") from None
    except (UnidentifiedImageError, OSError, SyntaxError) as err:
        raise SensorFileError(f"{path}: cannot decode camera image: {err}") from None
