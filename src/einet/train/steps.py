"""The optimisation loop both training stages share: the warm-up and every epoch."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable

import torch

from ..errors import EINetError


def take_steps(items: Iterable, loss_of: Callable[[object], dict], optimizer: torch.optim.Optimizer,
               on_step: Callable[[int, dict], None] | None = None, what: str = "training") -> tuple[float, float]:
    """One optimiser step on `loss_of(item)["total"]` for each item (a tqdm bar shows the running mean);
    returns (the mean total loss, the seconds spent waiting for the next item). A loss that is not finite
    stops `what` with an EINetError before its step is taken: nothing of it reaches the weights."""
    total, waited, done = 0.0, 0.0, 0
    ready = time.perf_counter()
    for done, item in enumerate(items, 1):
        waited += time.perf_counter() - ready  # this step waited this long for its batch
        losses = loss_of(item)
        if not torch.isfinite(losses["total"]).all():
            lr = optimizer.param_groups[0]["lr"]
            raise EINetError(f"{what}, step {done}: the loss is {losses['total'].item()} (not finite) at lr {lr:g}; "
                             "the training diverged (try a lower --lr); nothing of this epoch was saved")
        optimizer.zero_grad()
        losses["total"].backward()
        optimizer.step()
        total += losses["total"].item()
        if hasattr(items, "set_postfix"):
            items.set_postfix(loss=f"{total / done:.4f}")
        if on_step is not None:
            on_step(done - 1, losses)
        ready = time.perf_counter()
    return total / max(done, 1), waited
