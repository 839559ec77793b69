"""Readers of the sensor files: LiDAR sweeps (.pcd.bin) and camera images (JPEG)."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

from ..errors import SensorFileError
from .schema import LIDAR_POINT_DIMS

MAX_FILE_BYTES = 256 * 2**20  # a nuScenes sweep is ~0.7 MB, a camera JPEG ~0.2 MB: far above any real one
MAX_IMAGE_PIXELS = 64_000_000  # 40x nuScenes' 1600 x 900; a header claiming more is refused before decoding


def _check_regular_file(path: Path, what: str) -> None:
    """A sensor file is a regular file of plausible size (not a FIFO, device or folder that a read would block
    on or never finish), followed through symlinks: sample folders are often links to another disk."""
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise SensorFileError(f"{path}: {what} not found") from None
    except OSError as err:
        raise SensorFileError(f"{path}: cannot read {what}: {err.strerror or err}") from None
    if not stat.S_ISREG(info.st_mode):
        raise SensorFileError(f"{path}: {what} is not a regular file (a FIFO, device or folder)")
    if info.st_size > MAX_FILE_BYTES:
        raise SensorFileError(f"{path}: {what} of {info.st_size} bytes is implausibly large (> {MAX_FILE_BYTES})")


def read_lidar(path: str | Path) -> np.ndarray:
    """(N, 5) float32 points x, y, z, intensity, ring of a nuScenes `.pcd.bin`, checked for size and finiteness."""
    path = Path(path)
    _check_regular_file(path, "LiDAR file")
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
    # Beyond 10 km no LiDAR returns; squared, such coordinates overflow float32 into infinite depths.
    bad = ~(np.isfinite(points[:, :3]) & (np.abs(points[:, :3]) < 1e4)).all(axis=1)
    if bad.any():
        raise SensorFileError(f"{path}: {int(bad.sum())} point(s) with non-finite coordinates or beyond 10 km "
                              f"(first at row {int(np.argmax(bad))})")
    return points.copy()


def read_image(path: str | Path, at_least: tuple[int, int] | None = None,
               expect: tuple[int, int] | None = None) -> np.ndarray:
    """(H, W, 3) uint8 RGB of a camera image; SensorFileError names the file if missing or corrupt.

    With `at_least` (width, height), a JPEG is decoded at the smallest DCT scale (1/2, 1/4, 1/8) that keeps
    both sides at least that large: a 1600 x 900 view read for 640 x 352 decodes at 800 x 450, about a third
    of the full decode's time, and the resize that follows has a quarter of the pixels to read. With `expect`
    (width, height, as the sample_data table says), an image of another size is refused: its pixels would be
    projected with intrinsics made for another size.
    """
    path = Path(path)
    _check_regular_file(path, "camera image")
    try:
        with Image.open(path) as img:
            width, height = img.size
            if width * height > MAX_IMAGE_PIXELS:
                raise SensorFileError(f"{path}: camera image header claims {width} x {height} pixels, beyond "
                                      f"{MAX_IMAGE_PIXELS:,}; refused before decoding")
            if expect is not None and tuple(expect) != (width, height):
                raise SensorFileError(f"{path}: camera image is {width} x {height}, but sample_data.json says "
                                      f"{expect[0]} x {expect[1]}")
            if at_least is not None:
                img.draft("RGB", at_least)
            # convert() copies even an RGB image: a whole frame's copy per camera for nothing
            return np.asarray(img if img.mode == "RGB" else img.convert("RGB"))
    except FileNotFoundError:
        raise SensorFileError(f"{path}: camera image not found") from None
    except Image.DecompressionBombError:  # PIL's own limit, met while reading the header
        raise SensorFileError(f"{path}: camera image header claims more than {MAX_IMAGE_PIXELS:,} pixels; refused "
                              "before decoding") from None
    except (UnidentifiedImageError, OSError, SyntaxError) as err:
        raise SensorFileError(f"{path}: cannot decode camera image: {err}") from None
