"""The LiDAR range image: 32 x 1056, fov +10/-30 degrees, 80 m, points within 2 m removed (as LCPR)."""

from __future__ import annotations

import numpy as np

from ..geometry import range_image
from ..geometry.compiled import rows_outside_box
from ..geometry.projection import LIDAR_RANGE_SPEC, RangeImageSpec


def remove_close(points: np.ndarray, radius: float = 2.0) -> np.ndarray:
    """Drop points inside the square |x| < r and |y| < r around the sensor (nuscenes-devkit `remove_close`),
    which are returns from the ego vehicle itself. Returns `points` itself when none lies inside (the cache
    path filters once and passes the result on), a new array otherwise."""
    return rows_outside_box(np.asarray(points), radius)


def lidar_range_image(points: np.ndarray, spec: RangeImageSpec = LIDAR_RANGE_SPEC) -> np.ndarray:
    """(1, H, W) float32 range image of (N, >=3) LiDAR-frame points; nearest point wins, -1 where empty."""
    # float32 as LCPR's range projection of float32 scans (and nuScenes' .pcd.bin): the same pixels as it.
    return range_image(remove_close(points)[:, :3].astype(np.float32), spec).astype(np.float32)
