"""`einet benchmark build`: NUSC-PR splits for every requested location, written as documented JSON."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io import check_output, writer_lock
from ..nuscenes import NuScenesReader, dataset_fingerprint
from .config import SplitConfig
from .files import FORMAT, write_split
from .frames import location_frames
from .self_supervised import build_self_supervised, new_scenes
from .split import LocationSplit
from .supervised import build_supervised


def build_splits(reader: NuScenesReader, cfg: SplitConfig) -> list[LocationSplit]:
    splits = []
    if cfg.scheme == "self-supervised":
        first_time = {}  # scene index -> timestamp of its first keyframe (frames are in scene, time order)
        for i, s in enumerate(reader.scene_index.tolist()):
            first_time.setdefault(s, int(reader.timestamps[i]))
        scenes = sorted(first_time)
        new = new_scenes([reader.scenes[s].token for s in scenes],
                         np.array([first_time[s] for s in scenes], dtype=np.int64), cfg)
    for number, location in enumerate(cfg.locations):
        frames = location_frames(reader, location)
        if cfg.scheme == "supervised":
            splits.append(build_supervised(frames, cfg, number))
        else:
            splits.append(build_self_supervised(frames, cfg, number, new))
    return splits


def build(dataroot: str | Path, version: str, cfg: SplitConfig, out: str | Path,
          reader: NuScenesReader | None = None) -> dict:
    """Build and write the split; returns the manifest."""
    check_output(out, "split")
    reader = reader or NuScenesReader(dataroot, version)
    splits = build_splits(reader, cfg)
    manifest = {
        "format": FORMAT, "scheme": cfg.scheme, "protocol": cfg.protocol, "config": cfg.to_dict(),
        "dataroot": str(Path(dataroot)), "version": version, "dataset_fingerprint": dataset_fingerprint(reader),
        "locations": {s.frames.location: {**s.counts(), "flags": s.flags} for s in splits},
    }
    with writer_lock(out, "einet benchmark build"):
        return write_split(out, manifest, splits)
