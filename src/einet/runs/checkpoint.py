"""Checkpoint files (read and written through `Run`): weights and optimiser tensors as safetensors, everything
else as JSON, written atomically.

    RUN/checkpoints/epoch_<e>.safetensors   model.* and optimizer.<param>.<state> tensors, rng.torch
    RUN/checkpoints/epoch_<e>.json          epoch, step, model, preset, configs, scheduler state, RNG states

No pickle: a checkpoint can be inspected and exchanged safely. Resuming restores the optimiser moments and
the schedule; the training loop draws its randomness from generators seeded by (seed, epoch, step), so
training continues exactly.
"""

from __future__ import annotations

from pathlib import Path

import msgspec
import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from ..errors import EINetError
from ..io import atomic_path, read_json, write_json


def checkpoint_paths(run: Path, epoch: int) -> tuple[Path, Path]:
    folder = run / "checkpoints"
    return folder / f"epoch_{epoch:03d}.safetensors", folder / f"epoch_{epoch:03d}.json"


def save_checkpoint(run: Path, epoch: int, step: int, model, optimizer, scheduler, meta: dict) -> Path:
    tensors = {f"model.{k}": v.detach().contiguous() for k, v in model.state_dict().items()}
    opt = optimizer.state_dict()
    for index, state in opt["state"].items():
        for name, value in state.items():
            tensors[f"optimizer.{index}.{name}"] = torch.as_tensor(value).contiguous()
    tensors["rng.torch"] = torch.get_rng_state()
    weights, info = checkpoint_paths(run, epoch)
    weights.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(weights) as tmp:
        save_file(tensors, str(tmp))
    write_json(info, {**meta, "epoch": epoch, "step": step, "param_groups": opt["param_groups"],
                      "scheduler": scheduler.state_dict()})
    return weights


def load_checkpoint(run: Path, epoch: int, model, optimizer=None, scheduler=None, expect: dict | None = None) -> dict:
    """Restore into model (and optimiser, schedule, RNGs); refuses another model or preset, naming both."""
    weights, info_path = checkpoint_paths(run, epoch)
    info = read_json(info_path, "checkpoint record", "delete this epoch's two files and resume from the one before")
    try:
        tensors = load_file(str(weights))
    except FileNotFoundError:
        raise EINetError(f"{weights}: checkpoint file missing") from None
    except (OSError, RuntimeError, SafetensorError) as err:
        raise EINetError(f"{weights}: damaged or truncated checkpoint ({err})") from None
    for key, value in (expect or {}).items():
        value = msgspec.json.decode(msgspec.json.encode(value))  # compare as stored (tuples become lists)
        if info.get(key) != value:
            raise EINetError(f"{info_path}: checkpoint of {key} {info.get(key)!r}, but this run uses {value!r}")
    state = {k[len("model."):]: v for k, v in tensors.items() if k.startswith("model.")}
    missing, unexpected = model.load_state_dict(state, strict=False)
    if missing or unexpected:
        raise EINetError(f"{weights}: weights do not fit the model (missing {missing[:3]}, unexpected "
                         f"{unexpected[:3]})")
    if optimizer is not None:
        opt_state: dict = {}
        for k, v in tensors.items():
            if k.startswith("optimizer."):
                _, index, name = k.split(".", 2)
                opt_state.setdefault(int(index), {})[name] = v
        optimizer.load_state_dict({"state": opt_state, "param_groups": info["param_groups"]})
    if scheduler is not None:
        scheduler.load_state_dict(info["scheduler"])
        torch.set_rng_state(tensors["rng.torch"])
    return info
