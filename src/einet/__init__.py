"""EINet: fusion-based place recognition (LiDAR + six surround cameras) on nuScenes-format data."""

__version__ = "0.1.0"
