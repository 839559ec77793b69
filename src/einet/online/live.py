"""A frame's model inputs straight from its sensor files, as a vehicle has them: no preprocessing cache.

The same functions as the cache and the loader (`record_from_sensors`, `frame_inputs`), so that a map built
here and the frames a model was trained on see identical inputs; each call is timed by stage:
decode (LiDAR read, six JPEG decodes) and preprocess (range image, rendering, resizing).
"""

from __future__ import annotations

import time

import numpy as np

from ..data.tuples import collate, frame_inputs
from ..geometry import LIDAR_RANGE_SPEC
from ..nuscenes import Frame, NuScenesReader, read_image, read_lidar
from ..preprocess.cache import CacheConfig, record_from_sensors
from ..preprocess.lidar import lidar_range_image

NEEDS_RECORD = {"lidar_range", "calib"}
NEEDS_POINTS = {"points", "range_bev", "occupancy"}
DEFAULT_SIZE = (640, 352)  # (W, H) of the calibration of models without images
LIDAR_RANGE_SPEC_HW = (LIDAR_RANGE_SPEC.height, LIDAR_RANGE_SPEC.width)


class LiveInputs:
    """Batches for `model` from sensor files; `timings` accumulates seconds per stage of the last frames."""

    def __init__(self, reader: NuScenesReader, model):
        self.reader = reader
        self.keys = tuple(model.required_inputs)
        # A model that reads the range channel alone needs no colours: no JPEG decode, no rendering.
        self.range_only = "lidar_range" in self.keys and model.lidar_channels == 1 and "calib" not in self.keys
        self.size = model.image_size or DEFAULT_SIZE
        self.cache_cfg = CacheConfig(image_height=self.size[1], image_width=self.size[0])

    def decode(self, frame: Frame) -> tuple[np.ndarray, np.ndarray | None]:
        """The scan (N, 5) where the model reads LiDAR input and, where it reads images or rendered colours, the
        six views."""
        points = read_lidar(self.reader.path(frame.lidar)) if set(self.keys) & (NEEDS_RECORD | NEEDS_POINTS) else None
        wants_images = "images" in self.keys or ("lidar_range" in self.keys and not self.range_only)
        images = np.stack([read_image(self.reader.path(c)) for c in frame.cameras]) if wants_images else None
        return points, images

    def prepare(self, frame: Frame, points: np.ndarray, images: np.ndarray | None) -> dict:
        """One frame's (uncollated) model inputs from its decoded sensors."""
        if self.range_only:  # channel 0 as the cache has it; the colour channels empty (-1), unread
            record = {"range": lidar_range_image(points)[0], "rgbv": np.zeros((4, *LIDAR_RANGE_SPEC_HW), np.uint8)}
        else:
            record = (record_from_sensors(frame, points, images, self.cache_cfg, depth_targets=False)
                      if set(self.keys) & NEEDS_RECORD else None)
        return frame_inputs(frame, self.keys, self.size, (self.size[1], self.size[0]), record, points,
                            lambda: list(images))

    def batch(self, frames: list[Frame], timings: dict | None = None) -> dict:
        """The frames' batch; with `timings`, adds the seconds of "decode" and "preprocess"."""
        decode = prepare = 0.0
        inputs = []
        for frame in frames:
            start = time.perf_counter()
            points, images = self.decode(frame)
            decoded = time.perf_counter()
            inputs.append(self.prepare(frame, points, images))
            decode, prepare = decode + decoded - start, prepare + time.perf_counter() - decoded
        if timings is not None:
            timings["decode"] = timings.get("decode", 0.0) + decode
            timings["preprocess"] = timings.get("preprocess", 0.0) + prepare
        return collate(inputs)
