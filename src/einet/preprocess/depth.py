"""LiDAR -> camera: sparse depth targets, the nearest LiDAR depth at each pixel of each camera."""

from __future__ import annotations

import numpy as np

from .cameras import CameraProjection, project_to_cameras


def sparse_depth_targets(projection: CameraProjection, height: int, width: int,
                         min_depth: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """(flat index camera * H * W + row * W + col, float32 depth) of the nearest point at every hit pixel,
    indices ascending. `projection` at this (H, W) resolution."""
    col, row = np.floor(projection.u).astype(np.int64), np.floor(projection.v).astype(np.int64)
    ok = (projection.depth > min_depth) & (col < width) & (row < height)  # >= 0 already; rounding at the edge
    pixel = (projection.camera[ok] * height + row[ok]) * width + col[ok]
    depth = projection.depth[ok].astype(np.float32)
    # One sort of a packed key: the pixel in the high word, the depth's float32 bits (which order like the
    # depth for non-negative values) in the low word; the first key of each pixel holds its nearest depth.
    key = np.sort((pixel.astype(np.uint64) << np.uint64(32)) | depth.view(np.uint32).astype(np.uint64))
    first = np.ones(len(key), dtype=bool)
    pixels = key >> np.uint64(32)
    first[1:] = pixels[1:] != pixels[:-1]
    values = (key[first] & np.uint64(0xFFFFFFFF)).astype(np.uint32).view(np.float32)
    return pixels[first].astype(np.int64), values


def sparse_depth(points: np.ndarray, intrinsics: np.ndarray, lidar_to_cams: np.ndarray, height: int, width: int,
                 min_depth: float = 0.1) -> np.ndarray:
    """(C, H, W) float32 depth in metres along each camera's z axis, 0 where no point projects.

    points: (N, >=3) in the LiDAR frame; intrinsics (C, 3, 3) at the working resolution; lidar_to_cams
    (C, 4, 4) the full chain LiDAR -> ego(t_lidar) -> global -> ego(t_cam) -> camera.
    """
    projection = project_to_cameras(points, intrinsics, lidar_to_cams, (width, height), min_depth)
    pixels, values = sparse_depth_targets(projection, height, width, min_depth)
    out = np.zeros(len(intrinsics) * height * width, np.float32)
    out[pixels] = values
    return out.reshape(len(intrinsics), height, width)
