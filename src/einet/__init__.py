"""EINet: fusion-based place recognition (LiDAR + six surround cameras) on nuScenes-format data."""

__version__ = "0.1.0"


def __getattr__(name: str):
    """`einet.PlaceRecognizer`, `einet.PlaceMap` and `einet.FrameSelection`, imported on first use (they pull in
    torch)."""
    if name in ("PlaceRecognizer", "PlaceMap", "FrameSelection"):
        from . import online

        return getattr(online, name)
    raise AttributeError(f"module 'einet' has no attribute {name!r}")
