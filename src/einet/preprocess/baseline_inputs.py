"""The LiDAR inputs of the baselines, from the same points and the same spherical projection.

- CVTNet (BIT-MJY/CVTNet `tools/gen_ri_bev.py`): 10 channels = 5 multi-layer range images (all points, then
  range slices of 15 m up to 60 m) + 5 polar BEV images (all heights, then height slices of 4 m from -4 m),
  sharing the range image's yaw bins so a yaw rotation shifts both alike; BEV rows are radial bins, the
  value is height + sensor height with the highest point winning, 0 when empty. Adapted to nuScenes: the
  32 x 1056 grid and the +10/-30 degree field of view of our LiDAR range image.
- AdaFusion (MetaSLAM/AdaFusion): a binary occupancy grid of 72 x 72 x 48 voxels. NCLT's grid spans +-20 m x +-20 m x
  0-5 m; nuScenes streets are wider, so our default spans +-36 m x +-36 m x -2..8 m around the LiDAR.
- LCPR's 256 x 704 images are the cameras resized at load time (nothing to cache).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..geometry import LIDAR_RANGE_SPEC, RangeImageSpec, nearest_per_pixel, range_image, spherical_project
from .lidar import remove_close

CVTNET_RANGES = (0.0, 15.0, 30.0, 45.0, 60.0)
CVTNET_HEIGHTS = (-4.0, 0.0, 4.0, 8.0, 12.0)


def cvtnet_inputs(points: np.ndarray, spec: RangeImageSpec = LIDAR_RANGE_SPEC, sensor_height: float = 1.84,
                  ranges=CVTNET_RANGES, heights=CVTNET_HEIGHTS) -> np.ndarray:
    """(10, H, W) float32: 5 range layers (-1 empty) then 5 polar BEV height layers (0 empty)."""
    pts = remove_close(points)[:, :3].astype(np.float64)
    max_range = ranges[-1]
    spec = replace(spec, max_range=max_range)
    rng = np.linalg.norm(pts, axis=1)
    layers = [range_image(pts, spec)[0]]
    for lo, hi in zip(ranges[:-1], ranges[1:]):
        layers.append(range_image(pts, spec, valid=(rng >= lo) & (rng < hi))[0])
    # Polar BEV: same yaw column as the range image, row = radial bin, highest point wins.
    _, cols, _, _ = spherical_project(pts, spec)
    radial = np.linalg.norm(pts[:, :2], axis=1)
    rows = np.clip(np.floor(radial / max_range * spec.height), 0, spec.height - 1).astype(np.int64)
    z = pts[:, 2]
    inside = radial < max_range
    bev_masks = [inside & (z >= heights[0]) & (z < heights[-1])]
    bev_masks += [inside & (z >= lo) & (z < hi) for lo, hi in zip(heights[:-1], heights[1:])]
    for mask in bev_masks:
        image = np.zeros(spec.height * spec.width, np.float64)
        pixel = rows[mask] * spec.width + cols[mask]
        winner = nearest_per_pixel(pixel, heights[-1] - z[mask], spec.height * spec.width)  # highest wins
        hit = winner >= 0
        image[hit] = z[mask][winner[hit]] + sensor_height
        layers.append(image.reshape(spec.height, spec.width))
    return np.stack(layers).astype(np.float32)


def occupancy_grid(points: np.ndarray, shape=(72, 72, 48), extent=((-36.0, 36.0), (-36.0, 36.0), (-2.0, 8.0))
                   ) -> np.ndarray:
    """(X, Y, Z) uint8 binary occupancy of the LiDAR points (AdaFusion's voxel input)."""
    pts = remove_close(points)[:, :3]
    lo = np.array([e[0] for e in extent])
    size = np.array([e[1] - e[0] for e in extent]) / np.array(shape)
    idx = np.floor((pts - lo) / size).astype(np.int64)
    ok = ((idx >= 0) & (idx < np.array(shape))).all(1)
    grid = np.zeros(shape, np.uint8)
    grid[tuple(idx[ok].T)] = 1
    return grid
