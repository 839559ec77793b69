"""Batches for learned models from a NUSC-PR split and the preprocessing cache.

`FrameLoader` turns sample tokens into batch dicts (shared/DESIGN.md §2): `images` (B, 6, 3, H, W)
ImageNet-normalised at the working resolution, `lidar_range` (B, 5, 32, 1056) rendered range image,
`sparse_depth` (B, 6, H, W), `calib` {"intrinsics", "cam_to_lidar", "lidar_to_ego"}, `pose` (B, 4, 4).
`training_tuples` lists the split's (query, positives, negatives) in the order the losses expect.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from PIL import Image

from ..benchmark.files import load_manifest, load_set
from ..nuscenes import NuScenesReader, read_image
from ..preprocess.cache import load_record, rendered_from_record, sparse_to_dense
from .images import normalise_images


class FrameLoader:
    def __init__(self, reader: NuScenesReader, cache: str | Path):
        import msgspec

        self.reader, self.cache = reader, Path(cache)
        manifest = msgspec.json.decode((self.cache / "manifest.json").read_bytes())
        self.height, self.width = manifest["config"]["image_height"], manifest["config"]["image_width"]
        self.frames = {f.sample_token: f for f in reader.frames()}

    def _images(self, frame) -> torch.Tensor:
        views = [np.asarray(Image.fromarray(read_image(self.reader.path(c))).resize((self.width, self.height),
                                                                                    Image.BILINEAR))
                 for c in frame.cameras]
        return normalise_images(np.stack(views))

    def batch(self, tokens: list[str]) -> dict:
        images, ranges, depth, k, cam, ego, pose = [], [], [], [], [], [], []
        for t in tokens:
            frame = self.frames[t]
            record = load_record(self.cache, t)
            images.append(self._images(frame))
            ranges.append(torch.from_numpy(rendered_from_record(record)))
            depth.append(torch.from_numpy(sparse_to_dense(record, 6, self.height, self.width)))
            k.append(torch.from_numpy(record["intrinsics"]))
            cam.append(torch.from_numpy(record["cam_to_lidar"]))
            ego.append(torch.from_numpy(frame.lidar.sensor_to_ego.astype(np.float32)))
            pose.append(torch.from_numpy(frame.lidar.sensor_to_global.astype(np.float32)))
        return {"images": torch.stack(images), "lidar_range": torch.stack(ranges), "sparse_depth": torch.stack(depth),
                "calib": {"intrinsics": torch.stack(k), "cam_to_lidar": torch.stack(cam),
                          "lidar_to_ego": torch.stack(ego)},
                "pose": torch.stack(pose)}


def training_tuples(split_dir: str | Path, location: str | None = None) -> list[list[str]]:
    """[query, positive..., negative...] token lists of a split's training queries."""
    manifest = load_manifest(split_dir)
    out = []
    for loc in [location] if location else manifest["config"]["locations"]:
        s = load_set(split_dir, loc, "train")
        out += [[q, *p, *n] for q, p, n in zip(s.tokens, s.positives, s.negatives)]
    return out
