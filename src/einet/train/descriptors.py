"""Descriptors of a list of frames with a model in eval mode (validation, evaluation, negative mining)."""

from __future__ import annotations

import numpy as np
import torch
from tqdm import tqdm

from ..data import FrameLoader
from .distributed import to_device


def describe(model, loader: FrameLoader, tokens: list[str], batch_size: int = 8, progress: str | None = None,
             transform=None) -> np.ndarray:
    """(len(tokens), D) float32 descriptors, in eval mode, on the model's device; `progress` names a bar;
    `transform(batch)` changes each batch first (degraded sensors)."""
    device = next(iter(model.parameters()), torch.zeros(0)).device
    was_training = model.training
    model.eval()
    out = []
    with torch.no_grad():
        for i in tqdm(range(0, len(tokens), batch_size), desc=progress, disable=progress is None, leave=False):
            batch = loader.batch_for(model, tokens[i:i + batch_size])
            batch = to_device(transform(batch) if transform else batch, device)
            out.append(model(batch)["descriptor"].float().cpu().numpy())
    model.train(was_training)
    return np.concatenate(out) if out else np.zeros((0, 0), np.float32)
