"""The LiDAR range image: 32 x 1056, fov +10/-30 degrees, 80 m, points within 2 m removed (as LCPR)."""

from __future__ import annotations

import numpy as np

from ..geometry import LIDAR_RANGE_SPEC, RangeImageSpec, range_image


def remove_close(points: np.ndarray, radius: float = 2.0) -> np.ndarray:
    """Drop points inside the square |x| < r and |y| < r around the sensor (nuscenes-devkit `remove_close`),
    which are returns from the ego vehicle itself. Returns `points` itself when none lies inside (the cache
    path filters once and passes the result on), a new array otherwise."""
    points = np.asarray(points)
    keep = ~((np.abs(points[:, 0]) < radius) & (np.abs(points[:, 1]) < radius))
    return points if keep.all() else points[keep]


def lidar_range_image(points: np.ndarray, spec: RangeImageSpec = LIDAR_RANGE_SPEC) -> np.ndarray:
    """(1, H, W) float32 range image of (N, >=3) LiDAR-frame points; nearest point wins, -1 where empty."""
    # float32 as LCPR's range projection of float32 scans (and nuScenes' .pcd.bin): the same pixels as it.
    return range_image(remove_close(points)[:, :3].astype(np.float32), spec).astype(np.float32)
