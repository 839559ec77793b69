"""LiDAR points seen by the six cameras: one projection shared by the depth targets and the rendering.

A frame has ~34k points and six cameras, and each point lies in front of about half of them but inside
one or two images. So the projection keeps only the (camera, point) pairs that land in an image: everything
after it (nearest-wins depth, colour sampling) works on ~40k entries instead of 6 x 34k.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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
    n_cams, n = len(intrinsics), len(points)
    # K [R | t] of every camera stacked: one (3C, 4) x (4, N) product gives u z, v z and z of all pairs.
    proj = (intrinsics @ lidar_to_cams[:, :3, :]).reshape(3 * n_cams, 4).astype(np.float32)
    xyz1 = np.ones((4, n), np.float32)
    xyz1[:3] = points[:, :3].T
    image = proj @ xyz1
    z = image[2::3]  # (C, N)
    with np.errstate(divide="ignore", invalid="ignore"):  # pairs behind a camera are masked below
        u, v = image[0::3] / z, image[1::3] / z
    inside = z > min_depth
    inside &= u >= 0
    inside &= u < width
    inside &= v >= 0
    inside &= v < height
    pair = np.flatnonzero(inside)  # ascending: camera by camera, points in order
    camera, point = np.divmod(pair, n)
    return CameraProjection(camera, point, u.reshape(-1)[pair], v.reshape(-1)[pair], z.reshape(-1)[pair])
