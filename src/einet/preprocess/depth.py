"""LiDAR -> camera: sparse depth targets, the nearest LiDAR depth at each pixel of each camera."""

from __future__ import annotations

import numpy as np

from ..geometry.compiled import nearest_of_each_pixel, pixel_depth_keys
from .cameras import CameraProjection, project_to_cameras


def sparse_depth_targets(projection: CameraProjection, height: int, width: int,
                         min_depth: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """(flat index camera * H * W + row * W + col, float32 depth) of the nearest point at every hit pixel,
    indices ascending. `projection` at this (H, W) resolution."""
    # Packed keys (pixel, depth bits), grouped by pixel in linear time; each pixel keeps its nearest depth.
    depth = np.ascontiguousarray(projection.depth, dtype=np.float32)
    keys = pixel_depth_keys(projection.camera, projection.u, projection.v, depth, height, width,
                            np.float32(min_depth))
    cameras = int(projection.camera.max()) + 1 if len(projection.camera) else 0
    return nearest_of_each_pixel(keys, width, cameras * height)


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
