"""The input pipeline: torch Datasets of frames and of training tuples, read through DataLoader workers.

Worker processes decode the JPEGs, read the cache records and collate while the model steps, `prefetch`
batches ahead of it; on CUDA the batches arrive in pinned memory, so the copy to the GPU overlaps the step.
Loading is deterministic (nothing in it draws random numbers), so the batches and their order are the
same with any number of workers, and a resumed run reads exactly what an uninterrupted one would.
"""

from __future__ import annotations

import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset, Sampler

from ..errors import EINetError
from ..machine import default_workers
from ..spec import FrameRequest
from .sources import FrameSource, collate

PREFETCH = 4  # batches each worker keeps ready


def resolve_workers(workers: int) -> int:
    """-1 (the default of every command) means `default_workers()` ($EINET_WORKERS or the cores); 0 loads in
    the calling process."""
    return default_workers() if workers < 0 else workers


class FrameDataset(Dataset):
    """Item i: frame `tokens[i]`'s inputs (uncollated)."""

    def __init__(self, source: FrameSource, tokens: list[str], request: FrameRequest):
        self.source, self.tokens, self.request = source, list(tokens), request

    def __len__(self) -> int:
        return len(self.tokens)

    def __getitem__(self, i: int) -> dict:
        return self.source.frame_inputs(self.tokens[i], self.request)


class TupleDataset(Dataset):
    """Item i: tuple i ([query, positives..., negatives...]) as one collated batch; with `frames`, only its
    first `frames` (mined negatives: the query and its positives, the rest is mined in the training process)."""

    def __init__(self, source: FrameSource, tuples: list[list[str]], request: FrameRequest, frames: int | None = None):
        self.source, self.tuples, self.request, self.frames = source, tuples, request, frames

    def __len__(self) -> int:
        return len(self.tuples)

    def __getitem__(self, i: int) -> dict:
        return self.source.batch(self.tuples[i][:self.frames], self.request)


class EpochSteps(Sampler):
    """This process's steps of an epoch, as tuple indices: the epoch's order is a permutation seeded by
    (seed, epoch), `steps` long (cycling through the tuples when it is longer); rank r of `world` takes steps
    r, r + world, ..., the remainder dropped so that every rank takes as many. `set_epoch` before each epoch.
    With `weights` (one per tuple), the epoch's steps are drawn with replacement in proportion to them instead
    (oversampling some tuples, e.g. the night ones)."""

    def __init__(self, tuples: int, steps: int, seed: int, rank: int = 0, world: int = 1,
                 weights: np.ndarray | None = None):
        self.tuples, self.steps, self.seed, self.rank, self.world = tuples, steps, seed, rank, world
        self.weights = None if weights is None else np.asarray(weights, np.float64) / np.sum(weights)
        self.epoch = 1

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def step_numbers(self) -> range:
        return range(self.rank, self.steps - self.steps % self.world, self.world)

    def __iter__(self):
        rng = np.random.default_rng([self.seed, self.epoch])
        if self.weights is not None:
            order = rng.choice(self.tuples, size=self.steps, p=self.weights)
            return iter([int(order[step]) for step in self.step_numbers()])
        order = rng.permutation(self.tuples)
        return iter([int(order[step % self.tuples]) for step in self.step_numbers()])

    def __len__(self) -> int:
        return len(self.step_numbers())


def _loader(dataset: Dataset, workers: int, device: torch.device, persistent: bool, **kwargs) -> DataLoader:
    workers = resolve_workers(workers)
    # A generator of its own: a DataLoader draws its workers' base seed from it at every new iterator, which
    # would otherwise take a number from torch's global generator (the one dropout draws from) a different
    # number of times with and without persistent workers, and a resumed run would not continue exactly.
    return Loader(dataset, num_workers=workers, pin_memory=device.type == "cuda",
                  persistent_workers=persistent and workers > 0, prefetch_factor=PREFETCH if workers else None,
                  generator=torch.Generator().manual_seed(0), **kwargs)


class Loader(DataLoader):
    """A DataLoader whose workers' errors reach the user as the main process's would: an einet error in a
    worker is re-raised with its own one-line message (torch wraps it in the worker's whole traceback), and a
    worker that died (killed, out of memory) is one line that says so."""

    def __iter__(self):
        return _one_line_errors(super().__iter__())


def _one_line_errors(batches):
    try:
        yield from batches
    except EINetError as err:
        raise type(err)(_original_message(err)) from None
    except RuntimeError as err:
        if "exited unexpectedly" not in str(err) and "DataLoader worker" not in str(err):
            raise
        raise EINetError(f"a loading process died ({str(err).splitlines()[0]}): killed, or out of memory; run "
                         "again, or with --workers 0 to load in this process") from None


def _original_message(err: Exception) -> str:
    """The message a worker's exception was raised with, out of torch's "Caught X in DataLoader worker
    process N. Original Traceback ..." text (the message itself where it is not wrapped)."""
    text = str(err)
    if not text.startswith("Caught "):
        return text
    prefix = f"{type(err).__module__}.{type(err).__qualname__}: "
    lines = [line for line in text.splitlines() if line.startswith(prefix)]
    return lines[-1][len(prefix):] if lines else text.splitlines()[0]


def tuple_loader(dataset: TupleDataset, sampler: EpochSteps, workers: int, device: torch.device) -> DataLoader:
    """Batches of whole tuples in the sampler's order; the workers persist from epoch to epoch."""
    return _loader(dataset, workers, device, persistent=True, batch_size=None, sampler=sampler)


def frame_loader(dataset: FrameDataset, batch_size: int, workers: int, device: torch.device) -> DataLoader:
    """Batches of `batch_size` frames in the dataset's order (descriptors of a database, say)."""
    if len(dataset) <= batch_size:
        workers = 0  # one batch: starting a worker would cost more than it saves
    return _loader(dataset, workers, device, persistent=False, batch_size=batch_size, collate_fn=collate)
