"""LiDAR -> camera: sparse depth targets, the nearest LiDAR depth at each pixel of each camera."""

from __future__ import annotations

import numpy as np

from ..geometry import nearest_per_pixel, pinhole_project, transform_points


def sparse_depth(points: np.ndarray, intrinsics: np.ndarray, lidar_to_cams: np.ndarray, height: int, width: int,
                 min_depth: float = 0.1) -> np.ndarray:
    """(C, H, W) float32 depth in metres along each camera's z axis, 0 where no point projects.

    points: (N, >=3) in the LiDAR frame; intrinsics (C, 3, 3) at the working resolution; lidar_to_cams
    (C, 4, 4) the full chain LiDAR -> ego(t_lidar) -> global -> ego(t_cam) -> camera.
    """
    xyz = points[:, :3].astype(np.float64)
    out = np.zeros((len(intrinsics), height, width), np.float32)
    for c, (k, t) in enumerate(zip(intrinsics, lidar_to_cams)):
        uv, depth = pinhole_project(transform_points(t, xyz), k)
        col, row = np.floor(uv[:, 0]).astype(np.int64), np.floor(uv[:, 1]).astype(np.int64)
        ok = (depth > min_depth) & (col >= 0) & (col < width) & (row >= 0) & (row < height)
        pixel = row[ok] * width + col[ok]
        winner = nearest_per_pixel(pixel, depth[ok], height * width)
        hit = winner >= 0
        out[c].reshape(-1)[hit] = depth[ok][winner[hit]]
    return out
