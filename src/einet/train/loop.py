"""`einet train`: train a registered model on a NUSC-PR split from the preprocessing cache.

One step is one tuple (query + positives + negatives: the paper's batch of 7); each model brings its own
loss (`PlaceModel.training_loss`). Randomness comes from generators seeded by (seed, epoch, step), so
`--resume` continues exactly. Each epoch writes a checkpoint, appends to RUN/log.csv and TensorBoard events
(RUN/tensorboard) and, with validation, reports AR@N on the split's validation queries. Under torchrun
the tuples are shared out over the processes (`distributed.py`). With `negatives="mined"` each step's
negatives are mined from the database instead of read from the split (`mining.py`). With `warmup_steps`
a fresh run starts with the model's warm-up stage (`warmup.py`); its seconds count in epoch 1's.
"""

from __future__ import annotations

import contextlib
import csv
import time
from pathlib import Path

import msgspec
import numpy as np
import torch
from tqdm import tqdm

from ..benchmark.files import load_manifest, load_set
from ..benchmark.metrics import evaluate_descriptors
from ..data import CachedFrames, FrameDataset, FrameSource, TupleDataset, check_same_data, frame_loader, training_tuples
from ..data.pipeline import EpochSteps, tuple_loader
from ..data.sources import concat, take
from ..errors import EINetError
from ..io import atomic_path, read_json, write_json
from ..models import create_model, model_class
from ..nuscenes import NuScenesReader
from ..spec import request_for
from .checkpoint import latest_epoch, load_checkpoint, save_checkpoint
from .config import TrainConfig
from .descriptors import describe
from .distributed import Distributed, to_device
from .mining import NegativeMiner
from .warmup import warm_up


def validate(model, source: FrameSource, split: Path, locations=(), workers: int = -1) -> dict:
    """AR@N on the validation queries of the split's locations (all by default; micro-averaged)."""
    results, weights = [], []
    for location in locations or load_manifest(split)["config"]["locations"]:
        val, db = load_set(split, location, "val"), load_set(split, location, "database")
        if len(val) == 0 or len(db) == 0:
            continue
        r = evaluate_descriptors(describe(model, source, db.tokens, workers=workers),
                                 describe(model, source, val.tokens, workers=workers), val.ground_truth)
        results.append(r.recall_at)
        weights.append(r.queries)
    if not results:
        return {}
    return {f"val_ar@{n}": float(np.average([r[n] for r in results], weights=weights)) for n in results[0]}


def initialise(model, source: FrameSource, split: Path, seed: int, device: torch.device | None = None,
               workers: int = -1) -> None:
    """Data-dependent initialisation (NetVLAD's k-means) from random database frames of the split."""
    if not model.init_frames:
        return
    tokens = sorted({t for loc in load_manifest(split)["config"]["locations"]
                     for t in load_set(split, loc, "database").tokens})
    rng = np.random.default_rng([seed, 0])
    picked = [tokens[i] for i in rng.choice(len(tokens), min(model.init_frames, len(tokens)), replace=False)]
    device = device or torch.device("cpu")
    batches = frame_loader(FrameDataset(source, picked, request_for(model)), 8, workers, device)
    model.initialise(to_device(b, device) for b in batches)


def log_path(run: Path) -> Path:
    return run / "log.csv"


def run_info(run: Path) -> dict:
    """RUN/run.json: what was trained and how; EINetError naming the file when missing or damaged."""
    return read_json(run / "run.json", "run record", "it is written by `einet train`; train the run again")


# Settings a resumed run may change: more epochs, where it runs, whether it validates, how many processes
# load the data (none changes the weights).
RESUMABLE = ("epochs", "device", "validate", "workers")


def check_same_settings(run: Path, meta: dict) -> None:
    """Refuse to resume with other settings than the run's epochs were trained with, naming each one."""
    stored = run_info(run)
    asked = msgspec.json.decode(msgspec.json.encode(meta))
    changed = [f"{k}: {stored.get(k)!r} -> {asked[k]!r}" for k in ("model", "preset", "overrides")
               if stored.get(k) != asked[k]]
    # Runs made before recipes were trained with the paper's common one; which recipe named a value is moot.
    before = TrainConfig(model=asked["model"], recipe="paper-common").resolved().to_dict()
    trained = {**msgspec.json.decode(msgspec.json.encode(before)), **stored.get("train", {})}
    changed += [f"{k}: {trained.get(k)!r} -> {v!r}" for k, v in asked["train"].items()
                if k not in (*RESUMABLE, "model", "preset", "recipe") and trained.get(k) != v]
    if changed:
        raise EINetError(f"{run} was trained with other settings ({'; '.join(changed)}); resume with the same "
                         "ones, or train into another --out")


def _drop_rows_after(path: Path, epoch: int) -> None:
    """Keep log.csv's rows up to `epoch` (atomically rewritten)."""
    if not path.exists():
        return
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    kept = rows[:1] + [r for r in rows[1:] if r and int(r[0]) <= epoch]
    if len(kept) < len(rows):
        with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
            csv.writer(f).writerows(kept)


def _append_csv(path: Path, row: dict) -> None:
    new = not path.exists()
    with open(path, "a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(row))
        if new:
            writer.writeheader()
        writer.writerow(row)


def _split_hashes(run: Path, split: Path) -> tuple[str | None, str]:
    """(the content sha256 of the split the run's epochs were trained on, that of `split` now)."""
    stored = run_info(run).get("split_sha256")
    return stored, load_manifest(split)["content_sha256"]


def trained_on(run: Path, split: Path) -> bool:
    stored, current = _split_hashes(run, split)
    return stored == current


def check_trained_on(run: Path, split: Path) -> None:
    """Refuse a run whose earlier epochs were trained on other training tuples than `split` holds now."""
    stored, current = _split_hashes(run, split)
    if stored != current:
        raise EINetError(f"{run} was trained on a split with content sha256 {str(stored)[:16]}, but {split} has "
                         f"{current[:16]} (rebuilt or another split); delete the run or use another --out")


def make_optimizer(params: list, cfg: TrainConfig) -> torch.optim.Optimizer:
    """The recipe's optimiser (cfg resolved)."""
    if cfg.optimizer == "sgd":
        return torch.optim.SGD(params, lr=cfg.lr, momentum=cfg.momentum, weight_decay=cfg.weight_decay)
    return torch.optim.Adam(params, lr=cfg.lr, weight_decay=cfg.weight_decay, amsgrad=cfg.optimizer == "amsgrad")


def train(dataroot: str | Path, version: str, split: str | Path, cache: str | Path, run: str | Path,
          cfg: TrainConfig, resume: bool = False, progress: bool = True, **model_overrides) -> dict:
    run, split = Path(run), Path(split)
    dist = Distributed.start(cfg.device)
    torch.manual_seed(cfg.seed)
    name = f"{cfg.model}/{cfg.preset}"
    if model_class(cfg.model).training_free():
        raise EINetError(f"model {cfg.model!r} is training-free (no loss to train); evaluate it with einet evaluate")
    model = create_model(cfg.model, preset=cfg.preset, **model_overrides)
    if cfg.warmup_steps and not model.warmup:
        raise EINetError(f"train config: 'warmup_steps' is {cfg.warmup_steps}, but {name} has no warm-up stage")
    cfg = cfg.resolved()  # the recipe's settings filled in: what run.json records
    manifest = load_manifest(split)
    # Paths resolved: `einet evaluate` may run from another folder.
    meta = {"model": cfg.model, "preset": cfg.preset, "overrides": model_overrides, "train": cfg.to_dict(),
            "initialisation": model.initialisation,
            "split": str(split.resolve()), "split_sha256": manifest["content_sha256"],
            "cache": str(Path(cache).resolve())}
    reader = NuScenesReader(dataroot, version)
    check_same_data(reader, split, cache)
    source = CachedFrames(reader, cache)
    source.check_model(model, name)
    split_cfg = manifest["config"]
    positives, negatives = split_cfg["n_positives"], split_cfg["n_negatives"]
    # Tuples short of positives or negatives (a sparse database) cannot form the fixed-size batch: skipped.
    unknown = sorted(set(cfg.locations) - set(split_cfg["locations"]))
    if unknown:
        raise EINetError(f"{split}: no location(s) {unknown}; the split has {split_cfg['locations']}")
    tuples = [t for loc in cfg.locations or split_cfg["locations"] for t in training_tuples(split, loc)
              if len(t) == 1 + positives + negatives]
    if not tuples:
        raise EINetError(f"{split}: no complete training tuples (1 + {positives} + {negatives} frames)")
    miner = None
    if cfg.negatives == "mined":
        miner = NegativeMiner(split, cfg.locations or split_cfg["locations"], negatives, cfg.mine_candidates,
                              cfg.mine_hardest)
    model.to(dist.device)  # before the optimiser, so resumed optimiser state lands on the same device
    optimizer = make_optimizer([p for p in model.parameters() if p.requires_grad], cfg)
    scheduler = torch.optim.lr_scheduler.StepLR(optimizer, step_size=cfg.lr_step, gamma=cfg.lr_gamma)
    start = 0
    if resume:
        last = latest_epoch(run)
        if last is None:
            raise EINetError(f"{run}: nothing to resume (no checkpoints)")
        check_trained_on(run, split)
        check_same_settings(run, meta)
        _drop_rows_after(log_path(run), last)  # rows of an epoch that died before its checkpoint
        load_checkpoint(run, last, model, optimizer, scheduler,
                        expect={"model": cfg.model, "preset": cfg.preset, "overrides": model_overrides})
        start = last
    elif latest_epoch(run) is not None:
        raise EINetError(f"{run} already holds checkpoints; pass --resume or choose another --out")
    else:
        initialise(model, source, split, cfg.seed, dist.device, cfg.workers)
    steps = cfg.steps_per_epoch or len(tuples)
    if steps < dist.world:
        raise EINetError(f"{steps} steps per epoch cannot be shared out over {dist.world} processes")
    log = log_path(run)
    writer = None
    if dist.main:
        from torch.utils.tensorboard import SummaryWriter

        run.mkdir(parents=True, exist_ok=True)
        write_json(run / "run.json", meta)
        writer = SummaryWriter(str(run / "tensorboard"))
    warmup_seconds = 0.0
    if start == 0 and cfg.warmup_steps:  # before DDP wraps the model, which then shares rank 0's weights
        warmup_seconds = warm_up(model, source, tuples, cfg, dist.device, progress and dist.main, writer)
    net = dist.wrap(model)
    amp = cfg.amp and dist.device.type == "cuda"
    request = request_for(model, training=True)
    # This process's share of each epoch's steps (EpochSteps), read by the pipeline's workers; with mined
    # negatives the workers read each tuple's query and positives, and the negatives mined here after them.
    sampler = EpochSteps(len(tuples), steps, cfg.seed, dist.rank, dist.world)
    dataset = TupleDataset(source, tuples, request, frames=1 + positives if miner is not None else None)
    batches = tuple_loader(dataset, sampler, cfg.workers, dist.device)
    history = []
    for epoch in range(start + 1, cfg.epochs + 1):
        sampler.set_epoch(epoch)
        if miner is not None:
            miner.refresh(model, source, cfg.workers, progress=progress and dist.main)
        total, waited, t0 = 0.0, 0.0, time.perf_counter()
        bar = tqdm(zip(sampler.step_numbers(), list(sampler), batches), total=len(sampler),
                   desc=f"{cfg.model} epoch {epoch}/{cfg.epochs}", disable=not (progress and dist.main))
        ready = time.perf_counter()
        for done, (step, index, batch) in enumerate(bar, 1):
            waited += time.perf_counter() - ready  # the step waited this long for its batch
            batch = to_device(batch, dist.device)
            if miner is not None:
                rng = np.random.default_rng([cfg.seed, epoch, step])
                mined = miner.mine(model, take(batch, slice(0, 1)), tuples[index][0], rng)
                batch = concat(batch, to_device(source.batch(mined, request), dist.device))
            generator = torch.Generator().manual_seed(cfg.seed * 1_000_003 + epoch * 10_007 + step)
            autocast = torch.autocast("cuda", dtype=torch.bfloat16) if amp else contextlib.nullcontext()
            with autocast:
                losses = model.training_loss(net(batch), batch, positives, negatives, generator)
            optimizer.zero_grad()
            losses["total"].backward()
            optimizer.step()
            total += losses["total"].item()
            bar.set_postfix(loss=f"{total / done:.4f}")
            if writer is not None:
                for key, value in losses.items():
                    writer.add_scalar(f"train/{key}", value.item(), (epoch - 1) * steps + step)
            ready = time.perf_counter()
        scheduler.step()
        seconds = time.perf_counter() - t0
        # data_wait: the share of the epoch's step time spent waiting for batches (high: add --workers)
        row = {"epoch": epoch, "loss": total / max(1, len(sampler)), "lr": optimizer.param_groups[0]["lr"],
               "seconds": round(seconds + (warmup_seconds if epoch == 1 else 0.0), 2),
               "data_wait": round(waited / max(seconds, 1e-9), 4)}
        if dist.main:
            if cfg.validate:
                row.update(validate(model, source, split, cfg.locations, cfg.workers))
            for key, value in row.items():
                if key != "epoch":
                    writer.add_scalar(f"epoch/{key}", value, epoch)
            writer.flush()
            _append_csv(log, row)
            save_checkpoint(run, epoch, epoch * steps, model, optimizer, scheduler, meta)
        history.append(row)
        dist.barrier()
    if writer is not None:
        writer.close()
    return {"run": str(run), "epochs": history, "model": model}
