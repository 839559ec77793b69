"""Degraded sensors at query time: what a fusion model's descriptor does when a sensor fails.

`--degrade` takes comma-separated items, applied to the query frames only (the map was built from clean
drives):
- `no-lidar`: the scan is gone: the range image is empty (-1 everywhere), `points` hold no point, the
  CVTNet views and the voxel grid are empty;
- `no-camera:NAME` (e.g. no-camera:CAM_FRONT) or `no-cameras`: those images are black. The LiDAR
  rendering keeps the colours it was given (it comes from the cache); a live frame whose camera file is
  missing is refused with the file's name instead, never guessed;
- `dark:F`: images scaled by F in [0, 1] (night, underexposure);
- `noise:S`: Gaussian noise of standard deviation S (in units of the 0..1 intensity), clipped.
Each model then describes what it sees; no frame is dropped and nothing raises for a degraded input.
"""

from __future__ import annotations

import hashlib
import math

import torch

from ..data.sources import FrameSource
from ..errors import EINetError
from ..nuscenes.schema import CAMERAS
from ..spec import normalised, unnormalised


def parse_degradations(text: str) -> list[tuple[str, object]]:
    items = []
    for item in (x.strip() for x in text.split(",") if x.strip()):
        name, _, value = item.partition(":")
        if name in ("no-lidar", "no-cameras") and not value:
            items.append((name, None))
        elif name == "no-camera" and value in CAMERAS:
            items.append((name, CAMERAS.index(value)))
        elif name in ("dark", "noise"):
            try:
                number = float(value)
            except ValueError:
                number = -1.0
            # isfinite first: noise:inf or noise:nan would pass a comparison and score images of NaN
            if not (math.isfinite(number) and (0 <= number <= 1 if name == "dark" else number >= 0)):
                raise EINetError(f"--degrade {item!r}: {name} takes a finite number "
                                 f"({'0..1' if name == 'dark' else '>= 0'})")
            items.append((name, number))
        else:
            raise EINetError(f"--degrade {item!r}: expected no-lidar, no-cameras, no-camera:NAME (one of "
                             f"{', '.join(CAMERAS)}), dark:F or noise:S")
        if items[-1] in items[:-1] or name in ("dark", "noise") and [n for n, _ in items].count(name) > 1:
            raise EINetError(f"--degrade {item!r}: {name} is given more than once")
    return items


class DegradedFrames(FrameSource):
    """The frames of `source` with the degradations applied to each; the noise of frame `token` is drawn
    from a generator seeded by (seed, token), so it is the same in any process and any order."""

    def __init__(self, source: FrameSource, items: list[tuple[str, object]], seed: int = 0):
        self.source, self.items, self.seed, self.reader = source, items, seed, source.reader

    def frame_inputs(self, token: str, request) -> dict:
        digest = int.from_bytes(hashlib.sha256(f"{self.seed}/{token}".encode()).digest()[:8], "little")
        return degrade(self.source.frame_inputs(token, request), self.items, torch.Generator().manual_seed(digest))


def degrade(inputs: dict, items: list[tuple[str, object]], generator: torch.Generator | None = None) -> dict:
    """A copy of one frame's `inputs` with the degradations applied (keys it lacks are left alone)."""
    out = dict(inputs)
    for name, value in items:
        if name == "no-lidar":
            if "lidar_range" in out:
                out["lidar_range"] = torch.full_like(out["lidar_range"], -1.0)
            if "points" in out:
                out["points"] = out["points"][:0]
            if "range_bev" in out:  # 5 range layers (-1 empty), 5 BEV height layers (0 empty)
                out["range_bev"] = torch.cat([torch.full_like(out["range_bev"][:5], -1.0),
                                              torch.zeros_like(out["range_bev"][5:])])
            if "occupancy" in out:
                out["occupancy"] = torch.zeros_like(out["occupancy"])
        elif "images" in out:
            rgb = unnormalised(out["images"])
            if name == "no-cameras":
                rgb = torch.zeros_like(rgb)
            elif name == "no-camera":
                rgb = rgb.clone()
                rgb[value] = 0.0
            elif name == "dark":
                rgb = rgb * value
            else:
                noise = torch.randn(rgb.shape, generator=generator) * value
                rgb = (rgb + noise).clamp(0.0, 1.0)
            out["images"] = normalised(rgb)
    return out
