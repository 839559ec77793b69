"""LiDAR -> camera: sparse depth targets, the nearest LiDAR depth at each pixel of each camera."""

from __future__ import annotations

import numpy as np

from ..geometry import nearest_per_pixel_sparse
from .cameras import CameraProjection, project_to_cameras


def sparse_depth_targets(projection: CameraProjection, height: int, width: int,
                         min_depth: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """(flat index camera * H * W + row * W + col, depth) of the nearest point at every hit pixel, ascending."""
    uv, depth = projection.uv, projection.depth
    col, row = np.floor(uv[..., 0]).astype(np.int64), np.floor(uv[..., 1]).astype(np.int64)
    ok = (depth > min_depth) & (col >= 0) & (col < width) & (row >= 0) & (row < height)
    cam = np.broadcast_to(np.arange(len(depth))[:, None], depth.shape)
    pixel = (cam * height + row) * width + col
    pixels, winners = nearest_per_pixel_sparse(pixel[ok], depth[ok])
    return pixels, depth[ok][winners]


def sparse_depth(points: np.ndarray, intrinsics: np.ndarray, lidar_to_cams: np.ndarray, height: int, width: int,
                 min_depth: float = 0.1) -> np.ndarray:
    """(C, H, W) float32 depth in metres along each camera's z axis, 0 where no point projects.

    points: (N, >=3) in the LiDAR frame; intrinsics (C, 3, 3) at the working resolution; lidar_to_cams
    (C, 4, 4) the full chain LiDAR -> ego(t_lidar) -> global -> ego(t_cam) -> camera.
    """
    pixels, values = sparse_depth_targets(project_to_cameras(points, intrinsics, lidar_to_cams), height, width,
                                          min_depth)
    out = np.zeros(len(intrinsics) * height * width, np.float32)
    out[pixels] = values
    return out.reshape(len(intrinsics), height, width)
