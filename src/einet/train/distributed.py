"""Several GPUs or nodes: `torchrun --nproc-per-node N -m einet train ...` starts one process per device.

torchrun sets RANK, LOCAL_RANK and WORLD_SIZE; each process then takes every WORLD_SIZE-th tuple of the
epoch's order, DistributedDataParallel averages the gradients, and only rank 0 validates and writes the
checkpoint, the CSV log and the TensorBoard events. Without torchrun it is one process (world size 1).
Backend: NCCL on GPUs, gloo on CPUs (the CPU path is what the tests run).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import torch
import torch.distributed as dist

from ..errors import EINetError


@dataclass(frozen=True)
class Distributed:
    rank: int = 0
    world: int = 1
    device: torch.device = torch.device("cpu")

    @property
    def main(self) -> bool:
        return self.rank == 0

    @classmethod
    def start(cls, device: str = "auto") -> Distributed:
        world = int(os.environ.get("WORLD_SIZE", "1"))
        local = int(os.environ.get("LOCAL_RANK", "0"))
        if device == "auto":
            device = "cuda" if torch.cuda.is_available() else "cpu"
        try:
            dev = torch.device(f"cuda:{local}" if device == "cuda" else device)
        except RuntimeError:
            raise EINetError(f"--device {device!r}: not a torch device (auto, cpu, cuda or cuda:N)") from None
        if dev.type not in ("cpu", "cuda"):
            raise EINetError(f"--device {device!r}: einet trains on cpu, cuda or cuda:N (auto picks)")
        if dev.type == "cuda" and not torch.cuda.is_available():
            raise EINetError(f"--device {device}: no CUDA GPU is available here; use --device cpu or auto")
        if dev.type == "cuda" and (dev.index or 0) >= torch.cuda.device_count():
            raise EINetError(f"--device {device}: this machine has {torch.cuda.device_count()} GPU(s)")
        if dev.type == "cuda":
            torch.cuda.set_device(dev)
        if world > 1 and not dist.is_initialized():
            dist.init_process_group("nccl" if dev.type == "cuda" else "gloo")
        return cls(rank=int(os.environ.get("RANK", "0")), world=world, device=dev)

    def wrap(self, model: torch.nn.Module) -> torch.nn.Module:
        model.to(self.device)
        if self.world == 1:
            return model
        ids = [self.device.index] if self.device.type == "cuda" else None
        return torch.nn.parallel.DistributedDataParallel(model, device_ids=ids)

    def barrier(self) -> None:
        if self.world > 1:
            dist.barrier()

