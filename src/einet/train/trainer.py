"""`einet train`: train a registered model on a NUSC-PR split from the preprocessing cache.

One step is one tuple (query + positives + negatives: the paper's batch of 7); each model brings its own
loss (`PlaceModel.training_loss`). Randomness comes from generators seeded by (seed, epoch, step), so
`--resume` continues exactly. The `Trainer` prepares (checks, model, tuples, optimiser, resume or the
data-dependent initialisation), runs the model's warm-up stage on a fresh run (`warmup.py`; its seconds
count in epoch 1's), then per epoch takes the steps and ends the epoch: validation AR@N, the log row
(RUN/log.csv and TensorBoard) and the checkpoint, all through the run folder's owner (`einet.runs.Run`).
Under torchrun the tuples are shared out over the processes (`distributed.py`). With `negatives="mined"`
each step's negatives are mined from the database instead of read from the split (`mining.py`).
"""

from __future__ import annotations

import contextlib
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from ..benchmark.files import load_manifest, load_set, training_tuples
from ..data.pipeline import EpochSteps, TupleDataset, tuple_loader
from ..data.sources import concat, take
from ..errors import EINetError
from ..io import check_output, writer_lock
from ..models import create_model, model_class
from ..runs import Run, RunData, to_device
from ..spec import request_for
from .config import TrainConfig
from .distributed import Distributed
from .initialise import initialise
from .mining import NegativeMiner
from .steps import take_steps
from .validation import validate
from .warmup import warm_up


def make_optimizer(params: list, cfg: TrainConfig) -> torch.optim.Optimizer:
    """The recipe's optimiser (cfg resolved) over parameters, or over groups {"params", "lr_scale"} (the
    model's `parameter_groups`: a group's learning rate is the recipe's x its scale)."""
    if params and isinstance(params[0], dict):
        params = [{"params": g["params"], "lr": cfg.lr * g.get("lr_scale", 1.0)} for g in params if g["params"]]
    if cfg.optimizer == "sgd":
        return torch.optim.SGD(params, lr=cfg.lr, momentum=cfg.momentum, weight_decay=cfg.weight_decay)
    return torch.optim.Adam(params, lr=cfg.lr, weight_decay=cfg.weight_decay, amsgrad=cfg.optimizer == "amsgrad")


def complete_tuples(split: Path, locations) -> list[list[str]]:
    """The split's training tuples of `locations` with every positive and negative: tuples short of some (a
    sparse database) cannot form the fixed-size batch and are skipped."""
    split_cfg = load_manifest(split)["config"]
    unknown = sorted(set(locations) - set(split_cfg["locations"]))
    if unknown:
        raise EINetError(f"{split}: no location(s) {unknown}; the split has {split_cfg['locations']}")
    size = 1 + split_cfg["n_positives"] + split_cfg["n_negatives"]
    tuples = [t for loc in locations or split_cfg["locations"] for t in training_tuples(split, loc) if len(t) == size]
    if not tuples:
        raise EINetError(f"{split}: no complete training tuples (1 + {split_cfg['n_positives']} + "
                         f"{split_cfg['n_negatives']} frames)")
    return tuples


def tuple_weights(split: Path, tuples: list[list[str]], condition_weights: dict) -> np.ndarray | None:
    """Each tuple's weight in the epoch's draw: its query's condition's (1 where none is given); None without
    weights (every tuple in turn)."""
    if not condition_weights:
        return None
    condition = {}
    for loc in load_manifest(split)["config"]["locations"]:
        s = load_set(split, loc, "train")
        condition.update(zip(s.tokens, s.conditions))
    return np.array([float(condition_weights.get(condition[t[0]], 1.0)) for t in tuples])


class Trainer:
    def __init__(self, data: RunData, run: Run, cfg: TrainConfig, overrides: dict, progress: bool = True):
        self.data, self.run, self.overrides = data, run, dict(overrides)
        self.dist = Distributed.start(cfg.device)
        self.progress = progress and self.dist.main
        torch.manual_seed(cfg.seed)
        name = f"{cfg.model}/{cfg.preset}"
        if model_class(cfg.model).training_free():
            raise EINetError(f"model {cfg.model!r} is training-free (no loss to train); evaluate it with einet "
                             "evaluate")
        self.model = create_model(cfg.model, preset=cfg.preset, **self.overrides)
        if cfg.warmup_steps and not self.model.warmup:
            raise EINetError(f"train config: 'warmup_steps' is {cfg.warmup_steps}, but {name} has no warm-up stage")
        self.cfg = cfg.resolved()  # the recipe's settings filled in: what run.json records
        self.split = Path(data.split)
        split_cfg = load_manifest(self.split)["config"]
        self.positives, self.negatives = split_cfg["n_positives"], split_cfg["n_negatives"]
        self.source = data.frames()
        self.source.check_model(self.model, name)
        self.tuples = complete_tuples(self.split, self.cfg.locations)
        self.miner = None
        if self.cfg.negatives == "mined":
            self.miner = NegativeMiner(self.split, self.cfg.locations or split_cfg["locations"], self.negatives,
                                       self.cfg.mine_candidates, self.cfg.mine_hardest)
        self.model.to(self.dist.device)  # before the optimiser: resumed optimiser state lands on the same device
        self.optimizer = make_optimizer(self.model.parameter_groups(), self.cfg)
        self.scheduler = torch.optim.lr_scheduler.StepLR(self.optimizer, step_size=self.cfg.lr_step,
                                                         gamma=self.cfg.lr_gamma)
        self.steps = self.cfg.steps_per_epoch or len(self.tuples)
        if self.steps < self.dist.world:
            raise EINetError(f"{self.steps} steps per epoch cannot be shared out over {self.dist.world} processes")
        self.writer = None

    def meta(self) -> dict:
        """What run.json records: the model, the resolved config and the data (paths resolved: `einet evaluate`
        may run from another folder)."""
        return {"model": self.cfg.model, "preset": self.cfg.preset, "overrides": self.overrides,
                "train": self.cfg.to_dict(), "initialisation": self.model.initialisation,
                "split": str(self.split.resolve()), "split_sha256": load_manifest(self.split)["content_sha256"],
                "cache": str(Path(self.data.cache).resolve())}

    def prepare(self, resume: bool) -> int:
        """Resume the run (the epoch it had finished) or initialise a fresh one (0); the run folder is written."""
        last = self.run.latest_epoch()
        start = 0
        if resume:
            if last is None:
                raise EINetError(f"{self.run.path}: nothing to resume (no checkpoints)")
            self.run.check_trained_on(self.split)
            self.run.check_matches(self.cfg.to_dict(), self.overrides, TrainConfig().to_dict())
            self.run.drop_log_after(last)  # rows of an epoch that died before its checkpoint
            self.run.load_checkpoint(last, self.model, self.optimizer, self.scheduler)
            start = last
        elif last is not None:
            raise EINetError(f"{self.run.path} already holds checkpoints; pass --resume or choose another --out")
        else:
            initialise(self.model, self.source, self.split, self.cfg.seed, self.dist.device, self.cfg.workers)
        if self.dist.main:
            from torch.utils.tensorboard import SummaryWriter

            self.run.path.mkdir(parents=True, exist_ok=True)
            self.run.write_info(self.meta())
            self.writer = SummaryWriter(str(self.run.tensorboard_dir))
        if start == 0 and self.cfg.warmup_steps:  # before DDP wraps the model, which then shares rank 0's weights
            self.warmup_seconds = warm_up(self.model, self.source, self.tuples, self.cfg, self.dist.device,
                                          self.progress, self.writer)
        else:
            self.warmup_seconds = 0.0
        self._start_loading()
        return start

    def _start_loading(self) -> None:
        """This process's share of each epoch's steps (EpochSteps), read by the pipeline's workers; with mined
        negatives the workers read each tuple's query and positives, and the negatives are mined here."""
        self.net = self.dist.wrap(self.model)
        self.request = request_for(self.model, training=True)
        self.sampler = EpochSteps(len(self.tuples), self.steps, self.cfg.seed, self.dist.rank, self.dist.world,
                                  tuple_weights(self.split, self.tuples, self.cfg.condition_weights))
        frames = 1 + self.positives if self.miner is not None else None
        dataset = TupleDataset(self.source, self.tuples, self.request, frames=frames)
        self.batches = tuple_loader(dataset, self.sampler, self.cfg.workers, self.dist.device)

    def _loss(self, epoch: int, step: int, index: int, batch: dict) -> dict:
        """One step's losses (mined negatives appended first)."""
        batch = to_device(batch, self.dist.device)
        if self.miner is not None:
            rng = np.random.default_rng([self.cfg.seed, epoch, step])
            mined = self.miner.mine(self.model, take(batch, slice(0, 1)), self.tuples[index][0], rng)
            batch = concat(batch, to_device(self.source.batch(mined, self.request), self.dist.device))
        generator = torch.Generator().manual_seed(self.cfg.seed * 1_000_003 + epoch * 10_007 + step)
        amp = self.cfg.amp and self.dist.device.type == "cuda"
        with torch.autocast("cuda", dtype=torch.bfloat16) if amp else contextlib.nullcontext():
            return self.model.training_loss(self.net(batch), batch, self.positives, self.negatives, generator)

    def epoch(self, epoch: int) -> dict:
        """The epoch's steps; its log row (data_wait: the share of the step time spent waiting for batches;
        high: add --workers)."""
        self.sampler.set_epoch(epoch)
        if self.miner is not None:
            self.miner.refresh(self.model, self.source, self.cfg.workers, progress=self.progress)
        started = time.perf_counter()
        numbers = list(self.sampler.step_numbers())
        bar = tqdm(zip(numbers, list(self.sampler), self.batches), total=len(self.sampler),
                   desc=f"{self.cfg.model} epoch {epoch}/{self.cfg.epochs}", disable=not self.progress)


        def log(done: int, losses: dict) -> None:
            if self.writer is not None:
                for key, value in losses.items():
                    self.writer.add_scalar(f"train/{key}", value.item(), (epoch - 1) * self.steps + numbers[done])

        loss, waited = take_steps(bar, lambda item: self._loss(epoch, *item), self.optimizer, log,
                                  f"{self.cfg.model} epoch {epoch}")
        bad = [name for name, p in self.model.named_parameters() if not torch.isfinite(p).all()]
        if bad:
            raise EINetError(f"{self.cfg.model} epoch {epoch}: weights {bad[:3]} are not finite; the training "
                             "diverged (try a lower --lr); nothing of this epoch was saved")
        self.scheduler.step()
        seconds = time.perf_counter() - started
        return {"epoch": epoch, "loss": loss, "lr": self.optimizer.param_groups[0]["lr"],
                "seconds": round(seconds + (self.warmup_seconds if epoch == 1 else 0.0), 2),
                "data_wait": round(waited / max(seconds, 1e-9), 4)}

    def end_epoch(self, row: dict) -> None:
        """The epoch's hooks on the main process: validation, the log row, the checkpoint."""
        if self.dist.main:
            if self.cfg.validate and (self.cfg.validate_last or row["epoch"] < self.cfg.epochs):
                row.update(validate(self.model, self.source, self.split, self.cfg.locations, self.cfg.workers))
            for key, value in row.items():
                if key != "epoch":
                    self.writer.add_scalar(f"epoch/{key}", value, row["epoch"])
            self.writer.flush()
            self.run.append_log(row)
            self.run.save_checkpoint(row["epoch"], row["epoch"] * self.steps, self.model, self.optimizer,
                                     self.scheduler)
        self.dist.barrier()

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


def train(data: RunData, run: str | Path, cfg: TrainConfig, resume: bool = False, progress: bool = True,
          overrides: dict | None = None) -> dict:
    """Train `cfg.model` (with config `overrides`) on `data` into the run folder `run` (or continue it);
    {"run", "epochs": the log rows of this call, "model"}."""
    check_output(run, "run")
    trainer = Trainer(data, Run(run), cfg, overrides or {}, progress)
    # One writer per run: the main process holds the run's lock (the other ranks of DDP do not write).
    with writer_lock(run, "einet train") if trainer.dist.main else contextlib.nullcontext():
        start = trainer.prepare(resume)
        history = []
        for epoch in range(start + 1, trainer.cfg.epochs + 1):
            row = trainer.epoch(epoch)
            trainer.end_epoch(row)
            history.append(row)
        trainer.close()
    return {"run": str(run), "epochs": history, "model": trainer.model}
