"""Descriptors of a list of frames with a model in eval mode (validation, evaluation, negative mining, maps)."""

from __future__ import annotations

import numpy as np
import torch
from tqdm import tqdm

from ..data import FrameDataset, FrameSource, frame_loader
from ..errors import EINetError
from ..spec import FrameRequest, request_for
from .device import to_device

ROLES = ("database", "query")


def check_role(role: str) -> None:
    if role not in ROLES:
        raise EINetError(f"describe: role must be one of {', '.join(ROLES)}, got {role!r}")


def descriptor_of(outputs: dict, role: str = "database") -> torch.Tensor:
    """The descriptor a frame has in `role`: its "query_descriptor" as a query where the model makes one."""
    check_role(role)
    return outputs.get("query_descriptor", outputs["descriptor"]) if role == "query" else outputs["descriptor"]


def describe(model, source: FrameSource, tokens: list[str], batch_size: int = 8, progress: str | None = None,
             workers: int = -1, request: FrameRequest | None = None, role: str = "database") -> np.ndarray:
    """(len(tokens), D) float32 descriptors, in eval mode, on the model's device, the frames read by `workers`
    loading processes (-1: the default, 0: this one); `progress` names a bar; `request`: what to read
    (default: what the model reads); `role`: the frames as database frames or as queries (descriptor_of)."""
    check_role(role)  # before any frame is read
    device = next(iter(model.parameters()), torch.zeros(0)).device
    was_training = model.training
    model.eval()
    out = []
    batches = frame_loader(FrameDataset(source, tokens, request or request_for(model)), batch_size, workers, device)
    with torch.no_grad():
        for batch in tqdm(batches, desc=progress, disable=progress is None, leave=False):
            out.append(descriptor_of(model(to_device(batch, device)), role).float().cpu().numpy())
    model.train(was_training)
    vectors = np.concatenate(out) if out else np.zeros((0, 0), np.float32)
    bad = ~np.isfinite(vectors).all(axis=1)
    if bad.any():
        raise EINetError(f"{type(model).__name__}: descriptors of {int(bad.sum())} of {len(tokens)} frames are not "
                         f"finite (the first: {tokens[int(np.argmax(bad))]}); the weights may be NaN (a diverged "
                         "run): nothing was written")
    return vectors
