"""A model's warm-up stage (`PlaceModel.warmup`; EINet's: its camera branch learns depth from the LiDAR),
which the trainer runs before the first epoch of a fresh run: `warmup_steps` steps of `model.warmup_loss`,
one training frame each, with an Adam of its own.

The frames are those of the split's training tuples (queries and their database partners, never a test
query) in an order seeded by the run's seed. Under torchrun every process takes the same steps, and
DistributedDataParallel starts from rank 0's weights anyway.
"""

from __future__ import annotations

import time

import numpy as np
import torch
from tqdm import tqdm

from ..data import FrameDataset, FrameSource, frame_loader
from ..runs import to_device
from ..spec import request_for
from .config import TrainConfig
from .steps import take_steps


def warm_up(model, source: FrameSource, tuples: list[list[str]], cfg: TrainConfig, device: torch.device,
            progress: bool = True, writer=None) -> float:
    """Take the warm-up steps; the seconds they took."""
    started = time.perf_counter()
    frames = sorted({token for t in tuples for token in t})
    order = np.random.default_rng([cfg.seed, 0]).permutation(len(frames))
    tokens = [frames[order[step % len(frames)]] for step in range(cfg.warmup_steps)]
    request = request_for(model, keys=model.warmup_inputs)
    batches = frame_loader(FrameDataset(source, tokens, request), 1, cfg.workers, device)
    optimizer = torch.optim.Adam(model.warmup_parameters(), lr=cfg.warmup_lr)
    bar = tqdm(batches, total=len(tokens), desc=f"{cfg.model} warm-up", disable=not progress)

    def log(step: int, losses: dict) -> None:
        if writer is not None:
            writer.add_scalar("warmup/loss", losses["total"].item(), step)

    take_steps(bar, lambda batch: {"total": model.warmup_loss(to_device(batch, device))}, optimizer, log,
               f"{cfg.model} warm-up")
    return time.perf_counter() - started
