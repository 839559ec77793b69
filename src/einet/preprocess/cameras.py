"""LiDAR points seen by the six cameras: one projection shared by the depth targets and the rendering.

A frame has ~34k points and six cameras, and each point lies inside one or two images. So the projection
keeps only the (camera, point) pairs that land in an image: everything after it (nearest-wins depth, colour
sampling) works on those pairs instead of 6 x 34k.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import pinhole_project


@dataclass
class CameraProjection:
    """One entry per (camera, point) pair with the point in front of the camera and inside its image."""

    camera: np.ndarray  # (M,) int64 camera index, ascending
    point: np.ndarray  # (M,) int64 index into the projected points, ascending within a camera
    u: np.ndarray  # (M,) float32 continuous pixel coordinates: pixel (row, col) covers [col, col+1) x [row, row+1)
    v: np.ndarray
    depth: np.ndarray  # (M,) metres along the camera's z axis

    def scaled(self, sx: float, sy: float) -> CameraProjection:
        """The same projection for images resized by (sx, sy)."""
        return CameraProjection(self.camera, self.point, self.u * np.float32(sx), self.v * np.float32(sy),
                                self.depth)


def project_to_cameras(points: np.ndarray, intrinsics: np.ndarray, lidar_to_cams: np.ndarray,
                       image_size: tuple[int, int], min_depth: float = 0.1) -> CameraProjection:
    """(N, >=3) LiDAR-frame points into C cameras of (W, H) images; pairs nearer than min_depth are dropped.

    lidar_to_cams (C, 4, 4) is the full chain LiDAR -> ego(t_lidar) -> global -> ego(t_cam) -> camera
    (composed in float64 by the caller: its translation is the small LiDAR-to-camera offset); intrinsics
    (C, 3, 3) at that image size. Computed in float32 like nuscenes-devkit's point clouds: a hundredth of
    a millimetre in depth and about 1e-4 pixel at 1600 px.
    """
    width, height = image_size
    xyz = np.asarray(points[:, :3], dtype=np.float32)
    uv, depth = pinhole_project(xyz, np.asarray(intrinsics, np.float64), np.asarray(lidar_to_cams, np.float64))
    u, v = uv[..., 0], uv[..., 1]
    inside = (depth > min_depth) & (u >= 0) & (u < width) & (v >= 0) & (v < height)
    camera, point = np.nonzero(inside)
    return CameraProjection(camera, point, u[camera, point], v[camera, point], depth[camera, point])
