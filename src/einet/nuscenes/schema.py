"""The nuScenes schema, written down once: tables, fields, channels, file names, locations.

Both the reader (`einet.nuscenes.reader`) and the synthetic writer (`einet.synth`) use these
definitions, so the format cannot drift between what we write and what we read.
Source: nuscenes-devkit `docs/schema_nuscenes.md`.
"""

from __future__ import annotations

# All 13 tables the devkit's `NuScenes()` loads; a complete dataset has every one of them.
TABLES: tuple[str, ...] = (
    "category", "attribute", "visibility", "instance", "sensor", "calibrated_sensor",
    "ego_pose", "log", "scene", "sample", "sample_data", "sample_annotation", "map",
)

# Fields of every table (the devkit schema); the writer emits exactly these.
FIELDS: dict[str, tuple[str, ...]] = {
    "category": ("token", "name", "description"),
    "attribute": ("token", "name", "description"),
    "visibility": ("token", "level", "description"),
    "instance": ("token", "category_token", "nbr_annotations", "first_annotation_token",
                 "last_annotation_token"),
    "sensor": ("token", "channel", "modality"),
    "calibrated_sensor": ("token", "sensor_token", "translation", "rotation", "camera_intrinsic"),
    "ego_pose": ("token", "timestamp", "rotation", "translation"),
    "log": ("token", "logfile", "vehicle", "date_captured", "location"),
    "scene": ("token", "log_token", "nbr_samples", "first_sample_token", "last_sample_token",
              "name", "description"),
    "sample": ("token", "timestamp", "prev", "next", "scene_token"),
    "sample_data": ("token", "sample_token", "ego_pose_token", "calibrated_sensor_token",
                    "timestamp", "fileformat", "is_key_frame", "height", "width", "filename",
                    "prev", "next"),
    "sample_annotation": ("token", "sample_token", "instance_token", "visibility_token",
                          "attribute_tokens", "translation", "size", "rotation", "prev", "next",
                          "num_lidar_pts", "num_radar_pts"),
    "map": ("token", "log_tokens", "category", "filename"),
}

# The tables the place-recognition pipeline needs; the rest (above all sample_annotation) is never read.
READER_TABLES: tuple[str, ...] = (
    "log", "scene", "sample", "sample_data", "calibrated_sensor", "ego_pose", "sensor",
)

# Camera order used everywhere (axis 1 of `images`): clockwise from the front, as the NUSC-PR scripts.
CAMERAS: tuple[str, ...] = (
    "CAM_FRONT", "CAM_FRONT_RIGHT", "CAM_BACK_RIGHT", "CAM_BACK", "CAM_BACK_LEFT", "CAM_FRONT_LEFT",
)
LIDAR = "LIDAR_TOP"
RADARS: tuple[str, ...] = (
    "RADAR_FRONT", "RADAR_FRONT_LEFT", "RADAR_FRONT_RIGHT", "RADAR_BACK_LEFT", "RADAR_BACK_RIGHT",
)

LOCATIONS: tuple[str, ...] = (
    "boston-seaport", "singapore-onenorth", "singapore-queenstown", "singapore-hollandvillage",
)
# The abbreviations of the released NUSC-PR configs.
LOCATION_ABBR: dict[str, str] = {
    "boston-seaport": "bs", "singapore-onenorth": "son",
    "singapore-queenstown": "sq", "singapore-hollandvillage": "shv",
}

# A LiDAR sweep on disk: N x 5 float32 (x, y, z, intensity, ring index).
LIDAR_POINT_DIMS = 5


def sample_filename(logfile: str, channel: str, timestamp: int, keyframe: bool = True) -> str:
    """Relative path of a sensor file: `samples|sweeps/<CHANNEL>/<logfile>__<CHANNEL>__<timestamp>.<ext>`."""
    folder = "samples" if keyframe else "sweeps"
    ext = "pcd.bin" if channel.startswith("LIDAR") else ("pcd" if channel.startswith("RADAR") else "jpg")
    return f"{folder}/{channel}/{logfile}__{channel}__{timestamp}.{ext}"


def modality(channel: str) -> str:
    """The `sensor.modality` value of a channel name."""
    if channel.startswith("CAM"):
        return "camera"
    if channel.startswith("LIDAR"):
        return "lidar"
    if channel.startswith("RADAR"):
        return "radar"
    raise ValueError(f"unknown sensor channel {channel!r}")
