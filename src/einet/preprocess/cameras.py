"""LiDAR points seen by the six cameras: one batched projection shared by depth targets and rendering."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import pinhole_project, transform_points


@dataclass
class CameraProjection:
    uv: np.ndarray  # (C, N, 2) continuous pixel coordinates at the intrinsics' resolution
    depth: np.ndarray  # (C, N) metres along each camera's z axis

    def scaled(self, sx: float, sy: float) -> CameraProjection:
        """The same projection for images resized by (sx, sy)."""
        return CameraProjection(self.uv * np.array([sx, sy]), self.depth)


def project_to_cameras(points: np.ndarray, intrinsics: np.ndarray, lidar_to_cams: np.ndarray) -> CameraProjection:
    """(N, >=3) LiDAR-frame points into C cameras at once (full chain in lidar_to_cams (C, 4, 4))."""
    xyz = np.broadcast_to(points[None, :, :3].astype(np.float64), (len(intrinsics), len(points), 3))
    uv, depth = pinhole_project(transform_points(lidar_to_cams, xyz), intrinsics)
    return CameraProjection(uv, depth)
