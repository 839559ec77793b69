"""LiDAR points seen by the six cameras: one projection shared by the depth targets and the rendering.

A frame has ~34k points and six cameras, and each point lies in front of about half of them but inside
one or two images. So the projection keeps only the (camera, point) pairs that land in an image: everything
after it (nearest-wins depth, colour sampling) works on ~40k entries instead of 6 x 34k.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.compiled import project_pairs


@dataclass
class CameraProjection:
    """One entry per (camera, point) pair with the point in front of the camera and inside its image."""

    camera: np.ndarray  # (M,) int64 camera index, ascending
    point: np.ndarray  # (M,) int64 index into the projected points
    u: np.ndarray  # (M,) float32 continuous pixel coordinates: pixel (row, col) covers [col, col+1) x [row, row+1)
    v: np.ndarray
    depth: np.ndarray  # (M,) metres along the camera's z axis

    def scaled(self, sx: float, sy: float) -> CameraProjection:
        """The same projection for images resized by (sx, sy)."""
        return CameraProjection(self.camera, self.point, self.u * sx, self.v * sy, self.depth)


def project_to_cameras(points: np.ndarray, intrinsics: np.ndarray, lidar_to_cams: np.ndarray,
                       image_size: tuple[int, int], min_depth: float = 0.1) -> CameraProjection:
    """(N, >=3) LiDAR-frame points into C cameras of (W, H) images; pairs nearer than min_depth are dropped.

    lidar_to_cams (C, 4, 4) is the full chain LiDAR -> ego(t_lidar) -> global -> ego(t_cam) -> camera
    (composed in float64 by the caller: its translation is the small LiDAR-to-camera offset); intrinsics
    (C, 3, 3) at that image size. Computed in float32 like nuscenes-devkit's point clouds: a hundredth of
    a millimetre in depth and about 1e-4 pixel at 1600 px.
    """
    width, height = image_size
    # K [R | t] of every camera, composed in float64 and applied in float32 in one compiled pass over the
    # (camera, point) pairs: no (C, N) temporaries for the ~80% of pairs outside every image.
    proj = (intrinsics @ lidar_to_cams[:, :3, :]).astype(np.float32)
    x, y, z = (np.ascontiguousarray(points[:, i], dtype=np.float32) for i in range(3))
    camera, point, u, v, depth = project_pairs(proj, x, y, z, width, height, np.float32(min_depth))
    return CameraProjection(camera, point, u, v, depth)
