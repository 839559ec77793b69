"""Moving a batch dict of model inputs to a device (training, evaluation, maps, benchmarks)."""

from __future__ import annotations

import torch


def to_device(batch, device: torch.device):
    """A batch dict (nested dicts and lists of tensors) on `device`; pinned tensors copy asynchronously."""
    if isinstance(batch, torch.Tensor):
        return batch.to(device, non_blocking=True)
    if isinstance(batch, dict):
        return {k: to_device(v, device) for k, v in batch.items()}
    if isinstance(batch, list):
        return [to_device(v, device) for v in batch]
    return batch
