"""Batches for learned models from a NUSC-PR split and the preprocessing cache.

`FrameLoader` turns sample tokens into batch dicts (docs/architecture.md) with the keys a model asks for:
`images` (B, 6, 3, H, W) ImageNet-normalised at the model's size (the cache's working resolution by
default), `lidar_range` (B, 5, 32, 1056) rendered range image, `sparse_depth` (B, 6, H, W), `calib`
{"intrinsics", "cam_to_lidar", "lidar_to_ego"}, `pose` (B, 4, 4); from the LiDAR file: `points` (list of
(N, 4)), `range_bev` (B, 10, 32, 1056) CVTNet's views, `occupancy` (B, 72, 72, 48) AdaFusion's voxels.
`training_tuples` lists the split's (query, positives, negatives) in the order the losses expect.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from PIL import Image

from ..benchmark.files import load_manifest, load_set
from ..errors import EINetError
from ..nuscenes import NuScenesReader, read_image, read_lidar
from ..preprocess.baseline_inputs import cvtnet_inputs, occupancy_grid
from ..preprocess.cache import load_cache_manifest, load_record, rendered_from_record, sparse_to_dense
from .images import normalise_images

ALL_KEYS = ("images", "lidar_range", "sparse_depth", "calib", "pose", "points", "range_bev", "occupancy")
DEFAULT_KEYS = ("images", "lidar_range", "sparse_depth", "calib", "pose")
FROM_CACHE = {"lidar_range", "sparse_depth", "calib"}
FROM_POINTS = {"points", "range_bev", "occupancy"}
CACHE_SIZED = ("sparse_depth", "calib")  # inputs tied to the cache's working image resolution


class FrameLoader:
    def __init__(self, reader: NuScenesReader, cache: str | Path):
        self.reader, self.cache = reader, Path(cache)
        manifest = load_cache_manifest(self.cache)
        self.height, self.width = manifest["config"]["image_height"], manifest["config"]["image_width"]
        self.frames = {f.sample_token: f for f in reader.frames()}

    def _rgb(self, frame) -> list[np.ndarray]:
        return [read_image(self.reader.path(c)) for c in frame.cameras]

    def check_model(self, model, name: str) -> None:
        """Refuse a model whose camera geometry needs another working resolution than the cache's."""
        size = model.image_size
        keys = (*model.required_inputs, *model.training_inputs)
        if any(k in keys for k in CACHE_SIZED) and size != (self.width, self.height):
            raise EINetError(f"{self.cache} holds {self.width}x{self.height} inputs, but {name} works at "
                             f"{size[0]}x{size[1]}: run einet preprocess --image-size {size[0]}x{size[1]}")

    def batch_for(self, model, tokens: list[str], training: bool = False) -> dict:
        """What the model reads, and with `training` what its loss reads too."""
        keys = (*model.required_inputs, *(model.training_inputs if training else ()))
        return self.batch(tokens, keys, model.image_size)

    def batch(self, tokens: list[str], keys=DEFAULT_KEYS, image_size: tuple[int, int] | None = None) -> dict:
        """The batch keys asked for; images resized to `image_size` (width, height), by default the cache's."""
        unknown = set(keys) - set(ALL_KEYS)
        if unknown:
            raise EINetError(f"unknown batch key(s) {sorted(unknown)}; known: {ALL_KEYS}")
        return collate([self._frame_inputs(t, keys, image_size or (self.width, self.height)) for t in tokens])

    def _frame_inputs(self, token: str, keys, size: tuple[int, int]) -> dict:
        frame = self.frames[token]
        record = load_record(self.cache, token) if set(keys) & FROM_CACHE else None
        points = read_lidar(self.reader.path(frame.lidar)) if set(keys) & FROM_POINTS else None
        return frame_inputs(frame, keys, size, (self.height, self.width), record, points, lambda: self._rgb(frame))


def resized_images(rgb: list[np.ndarray], size: tuple[int, int]) -> torch.Tensor:
    """Six (H, W, 3) uint8 views -> (6, 3, h, w) ImageNet-normalised at size (w, h)."""
    return normalise_images(np.stack([np.asarray(Image.fromarray(v).resize(size, Image.BILINEAR)) for v in rgb]))


def frame_inputs(frame, keys, size: tuple[int, int], cache_size: tuple[int, int], record: dict | None,
                 points: np.ndarray | None, rgb) -> dict:
    """One frame's batch entries `keys` from its cache record (or one made from the sensors), its scan and
    `rgb()`, the decoded views (called only when images are asked for). cache_size: the record's (H, W)."""
    make = {
        "images": lambda: resized_images(rgb(), size),
        "lidar_range": lambda: torch.from_numpy(rendered_from_record(record)),
        "sparse_depth": lambda: torch.from_numpy(sparse_to_dense(record, 6, *cache_size)),
        "calib": lambda: {"intrinsics": torch.from_numpy(record["intrinsics"]),
                          "cam_to_lidar": torch.from_numpy(record["cam_to_lidar"]),
                          "lidar_to_ego": torch.from_numpy(frame.lidar.sensor_to_ego.astype(np.float32))},
        "pose": lambda: torch.from_numpy(frame.lidar.sensor_to_global.astype(np.float32)),
        "points": lambda: torch.from_numpy(points[:, :4]),
        "range_bev": lambda: torch.from_numpy(cvtnet_inputs(points)),
        "occupancy": lambda: torch.from_numpy(occupancy_grid(points)),
    }
    return {k: make[k]() for k in keys}


def collate(frames: list[dict]) -> dict:
    """Per-frame dicts -> one batch: tensors stacked, nested dicts likewise, `points` kept as a list."""
    out = {}
    for key, first in frames[0].items():
        values = [f[key] for f in frames]
        if key == "points":
            out[key] = values
        elif isinstance(first, dict):
            out[key] = collate(values)
        else:
            out[key] = torch.stack(values)
    return out


def check_same_data(reader: NuScenesReader, split_dir: str | Path, cache: str | Path) -> None:
    """Refuse a split and a cache (or either and the dataroot) made from different data, naming both sides."""
    from ..nuscenes import dataset_fingerprint

    split_print = load_manifest(split_dir)["dataset_fingerprint"]
    manifest = load_cache_manifest(cache)
    cache_print = manifest.get("dataset_fingerprint")
    if split_print != cache_print:
        raise EINetError(f"split {split_dir} (data fingerprint {split_print}) and cache {cache} (fingerprint "
                         f"{cache_print}, made from {manifest.get('dataroot')}) come from different data")
    here = dataset_fingerprint(reader)
    if split_print != here:
        raise EINetError(f"split {split_dir} and cache {cache} (data fingerprint {split_print}) were not made "
                         f"from {reader.dataroot}/{reader.version} (fingerprint {here})")


def training_tuples(split_dir: str | Path, location: str | None = None) -> list[list[str]]:
    """[query, positive..., negative...] token lists of a split's training queries."""
    manifest = load_manifest(split_dir)
    out = []
    for loc in [location] if location else manifest["config"]["locations"]:
        s = load_set(split_dir, loc, "train")
        out += [[q, *p, *n] for q, p, n in zip(s.tokens, s.positives, s.negatives)]
    return out
