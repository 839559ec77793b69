"""`einet train`: train a registered model on a NUSC-PR split from the preprocessing cache.

One step is one tuple (query + positives + negatives: the paper's batch of 7). Randomness comes from
generators seeded by (seed, epoch, step), so `--resume` continues exactly. Each epoch writes a checkpoint,
appends to RUN/log.csv and, with validation, reports AR@N on the split's validation queries.
"""

from __future__ import annotations

import csv
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from ..benchmark.files import load_manifest, load_set
from ..benchmark.metrics import evaluate_descriptors
from ..data import FrameLoader, training_tuples
from ..errors import EINetError
from ..io import write_json
from ..models import create_model
from ..models.einet.loss import einet_loss
from ..nuscenes import NuScenesReader
from .checkpoint import latest_epoch, load_checkpoint, save_checkpoint
from .config import TrainConfig


def describe(model, loader: FrameLoader, tokens: list[str], batch_size: int = 8) -> np.ndarray:
    model.eval()
    out = []
    with torch.no_grad():
        for i in range(0, len(tokens), batch_size):
            out.append(model(loader.batch(tokens[i:i + batch_size]))["descriptor"].numpy())
    model.train()
    return np.concatenate(out) if out else np.zeros((0, 0), np.float32)


def validate(model, loader: FrameLoader, split: Path) -> dict:
    """AR@N on the validation queries of every location of the split (micro-averaged)."""
    results, weights = [], []
    for location in load_manifest(split)["config"]["locations"]:
        val, db = load_set(split, location, "val"), load_set(split, location, "database")
        if len(val) == 0 or len(db) == 0:
            continue
        r = evaluate_descriptors(describe(model, loader, db.tokens), describe(model, loader, val.tokens),
                                 val.ground_truth)
        results.append(r.recall_at)
        weights.append(r.queries)
    if not results:
        return {}
    return {f"val_ar@{n}": float(np.average([r[n] for r in results], weights=weights)) for n in results[0]}


def train(dataroot: str | Path, version: str, split: str | Path, cache: str | Path, run: str | Path,
          cfg: TrainConfig, resume: bool = False, progress: bool = True, **model_overrides) -> dict:
    run, split = Path(run), Path(split)
    torch.manual_seed(cfg.seed)
    model = create_model(cfg.model, preset=cfg.preset, **model_overrides)
    if not hasattr(model, "posenet"):
        raise EINetError(f"model {cfg.model!r} has no training loss in einet train yet")
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    scheduler = torch.optim.lr_scheduler.StepLR(optimizer, step_size=cfg.lr_step, gamma=cfg.lr_gamma)
    meta = {"model": cfg.model, "preset": cfg.preset, "overrides": model_overrides, "train": cfg.to_dict(),
            "split": str(split), "cache": str(cache)}
    start = 0
    if resume:
        last = latest_epoch(run)
        if last is None:
            raise EINetError(f"{run}: nothing to resume (no checkpoints)")
        load_checkpoint(run, last, model, optimizer, scheduler,
                        expect={"model": cfg.model, "preset": cfg.preset, "overrides": model_overrides})
        start = last
    elif latest_epoch(run) is not None:
        raise EINetError(f"{run} already holds checkpoints; pass --resume or choose another --out")
    loader = FrameLoader(NuScenesReader(dataroot, version), cache)
    want = (model.cfg.image_width, model.cfg.image_height)
    if (loader.width, loader.height) != want:
        raise EINetError(f"{cache} holds {loader.width}x{loader.height} inputs, but {cfg.model}/{cfg.preset} works "
                         f"at {want[0]}x{want[1]}: run einet preprocess --image-size {want[0]}x{want[1]}")
    split_cfg = load_manifest(split)["config"]
    positives, negatives = split_cfg["n_positives"], split_cfg["n_negatives"]
    # Tuples short of positives or negatives (a sparse database) cannot form the fixed-size batch: skipped.
    tuples = [t for t in training_tuples(split) if len(t) == 1 + positives + negatives]
    if not tuples:
        raise EINetError(f"{split}: no complete training tuples (1 + {positives} + {negatives} frames)")
    steps = cfg.steps_per_epoch or len(tuples)
    log = run / "log.csv"
    run.mkdir(parents=True, exist_ok=True)
    write_json(run / "run.json", meta)
    history = []
    for epoch in range(start + 1, cfg.epochs + 1):
        order = np.random.default_rng([cfg.seed, epoch]).permutation(len(tuples))
        total, t0 = 0.0, time.perf_counter()
        bar = tqdm(range(steps), desc=f"epoch {epoch}/{cfg.epochs}", disable=not progress)
        for step in bar:
            tokens = tuples[order[step % len(order)]]
            batch = loader.batch(tokens)
            losses = einet_loss(model, model(batch), batch, positives, negatives,
                                torch.Generator().manual_seed(cfg.seed * 1_000_003 + epoch * 10_007 + step))
            optimizer.zero_grad()
            losses["total"].backward()
            optimizer.step()
            total += losses["total"].item()
            bar.set_postfix(loss=f"{total / (step + 1):.4f}")
        scheduler.step()
        row = {"epoch": epoch, "loss": total / steps, "lr": optimizer.param_groups[0]["lr"],
               "seconds": round(time.perf_counter() - t0, 2)}
        if cfg.validate:
            row.update(validate(model, loader, split))
        history.append(row)
        new = not log.exists()
        with open(log, "a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(row))
            if new:
                writer.writeheader()
            writer.writerow(row)
        save_checkpoint(run, epoch, epoch * steps, model, optimizer, scheduler, meta)
    return {"run": str(run), "epochs": history, "model": model}
