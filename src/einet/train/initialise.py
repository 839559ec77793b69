"""A model's data-dependent initialisation (NetVLAD's k-means of its centroids) before the first step."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from ..benchmark.files import load_manifest, load_set
from ..data import FrameDataset, FrameSource, frame_loader
from ..runs import to_device
from ..spec import request_for


def initialise(model, source: FrameSource, split: Path, seed: int, device: torch.device | None = None,
               workers: int = -1) -> None:
    """`model.initialise` from `model.init_frames` random database frames of the split (nothing for models
    without such a stage)."""
    if not model.init_frames:
        return
    tokens = sorted({t for loc in load_manifest(split)["config"]["locations"]
                     for t in load_set(split, loc, "database").tokens})
    rng = np.random.default_rng([seed, 0])
    picked = [tokens[i] for i in rng.choice(len(tokens), min(model.init_frames, len(tokens)), replace=False)]
    device = device or torch.device("cpu")
    batches = frame_loader(FrameDataset(source, picked, request_for(model)), 8, workers, device)
    model.initialise(to_device(b, device) for b in batches)
