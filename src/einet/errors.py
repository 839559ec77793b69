"""Errors raised on bad input. Each message names the file, token or field that is wrong."""


class EINetError(Exception):
    """Base class of every error the library raises on purpose."""


class DatasetError(EINetError):
    """A nuScenes-format dataroot is incomplete or inconsistent (missing table, field, token)."""


class SensorFileError(EINetError):
    """A sensor file (LiDAR .pcd.bin, camera image) is missing, truncated or corrupt."""
