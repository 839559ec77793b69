"""LiDAR -> camera: sparse depth targets, the nearest LiDAR depth at each pixel of each camera."""

from __future__ import annotations

import numpy as np

from ..geometry import nearest_per_pixel
from .cameras import CameraProjection, project_to_cameras


def sparse_depth_targets(projection: CameraProjection, height: int, width: int,
                         min_depth: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """(flat index camera * H * W + row * W + col, float32 depth) of the nearest point at every hit pixel,
    indices ascending. `projection` at this (H, W) resolution."""
    p = projection
    col, row = np.floor(p.u).astype(np.int64), np.floor(p.v).astype(np.int64)
    ok = (p.depth > min_depth) & (col < width) & (row < height)  # >= 0 already; < may fail after scaling
    depth = np.asarray(p.depth[ok], dtype=np.float32)
    pixel = (p.camera[ok] * height + row[ok]) * width + col[ok]
    # Compete only among the pixels hit (a few per cent of 6 x H x W), numbered in ascending order.
    pixels, bin_of_pair = np.unique(pixel, return_inverse=True)
    return pixels, depth[nearest_per_pixel(bin_of_pair, depth, len(pixels))]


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
