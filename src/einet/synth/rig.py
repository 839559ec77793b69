"""The nuScenes-like sensor rig: six cameras and an HDL-32E-like LiDAR on the ego vehicle.

Extrinsics approximate the nuScenes calibration (ego frame: x forward, y left, z up); the LiDAR frame
has x right and y forward as LIDAR_TOP; cameras have x right, y down, z forward. Front cameras see about
64° horizontally, the back camera about 90°, the side cameras about 70°, all at the 1600 x 900 aspect.
Each camera fires when the spinning LiDAR sweeps past its viewing direction, so its timestamp (and its
ego pose) differs from the LiDAR's by up to ~25 ms: the full transform chain matters.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import make_transform
from ..nuscenes.schema import RADARS

# channel: (translation x, y, z in ego, yaw in degrees, horizontal field of view in degrees)
_CAMERA_MOUNTS = {
    "CAM_FRONT": ((1.70, 0.02, 1.51), 0.0, 64.0),
    "CAM_FRONT_RIGHT": ((1.55, -0.49, 1.50), -55.0, 70.0),
    "CAM_BACK_RIGHT": ((1.03, -0.48, 1.57), -110.0, 70.0),
    "CAM_BACK": ((0.03, 0.00, 1.57), 180.0, 90.0),
    "CAM_BACK_LEFT": ((1.05, 0.48, 1.56), 110.0, 70.0),
    "CAM_FRONT_LEFT": ((1.52, 0.49, 1.51), 55.0, 70.0),
}
LIDAR_TRANSLATION = (0.94, 0.0, 1.84)
LIDAR_SPIN_S = 0.05  # 20 Hz rotation


@dataclass(frozen=True)
class LidarModel:
    rings: int = 32
    fov_up_deg: float = 10.67
    fov_down_deg: float = -30.67
    points_per_ring: int = 1084
    max_range: float = 70.0
    range_noise: float = 0.02  # metres, 1 sigma
    dropout: float = 0.02

    def ring_elevations(self) -> np.ndarray:
        """Elevation of each ring in radians, ring 0 lowest (as HDL-32E ring indices, bottom up)."""
        return np.radians(np.linspace(self.fov_down_deg, self.fov_up_deg, self.rings))


@dataclass(frozen=True)
class Rig:
    width: int
    height: int

    def camera_intrinsics(self, channel: str) -> np.ndarray:
        _, _, hfov = _CAMERA_MOUNTS[channel]
        f = (self.width / 2) / np.tan(np.radians(hfov) / 2)
        return np.array([[f, 0, self.width / 2], [0, f, self.height / 2], [0, 0, 1.0]])

    @staticmethod
    def camera_to_ego(channel: str) -> np.ndarray:
        t, yaw, _ = _CAMERA_MOUNTS[channel]
        c, s = np.cos(np.radians(yaw)), np.sin(np.radians(yaw))
        # Columns: camera x (right), y (down), z (forward) expressed in the ego frame.
        rot = np.array([[s, 0, c], [-c, 0, s], [0, -1, 0]], dtype=float)
        return make_transform(rot, np.array(t, float))

    @staticmethod
    def lidar_to_ego() -> np.ndarray:
        rot = np.array([[0, 1, 0], [-1, 0, 0], [0, 0, 1]], dtype=float)  # lidar x -> ego -y, lidar y -> ego x
        return make_transform(rot, np.array(LIDAR_TRANSLATION, float))

    @staticmethod
    def time_offset_us(channel: str) -> int:
        """Capture time relative to the LiDAR keyframe: a camera fires when the LiDAR (starting at the back,
        spinning clockwise) faces it; radars run on their own 13 Hz clock."""
        if channel == "LIDAR_TOP":
            return 0
        if channel.startswith("RADAR"):
            return 9000 + 7000 * RADARS.index(channel)
        _, yaw, _ = _CAMERA_MOUNTS[channel]
        turn = ((180.0 - yaw) % 360.0) / 360.0  # fraction of the sweep from the back, clockwise
        return int(round((turn - 0.5) * LIDAR_SPIN_S * 1e6))

