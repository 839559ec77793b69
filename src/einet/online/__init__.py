"""Online place recognition: a map database of earlier drives, queries from raw sensor files, live replay."""

from .map_store import Match, PlaceMap
from .recognizer import FrameSelection, PlaceRecognizer

__all__ = ["FrameSelection", "Match", "PlaceMap", "PlaceRecognizer"]
