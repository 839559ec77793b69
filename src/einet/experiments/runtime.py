"""Table IV: EINet's runtime per module (ms per frame, batch 1, inference), beside the paper's A100 figures.

Timing needs no trained or ImageNet weights (nothing is downloaded): the preset, randomly initialised. The
result's shape ({"preset", "device", "runs": {"fp32" | "autocast bf16": {module: ms}}}) is what the verdict
reads; `benchmarks/einet_runtime.py` prints the same measurement as a benchmark table.
"""

from __future__ import annotations

import platform

import torch

from ..models import create_model, random_init
from ..models.summary import example_batch
from ..report.runtime import PAPER_MS, module_times
from ..runs import to_device


def einet_runtime(preset: str = "paper", device: str = "cpu", repeat: int = 5) -> dict:
    """fp32 module times of EINet at `preset` (and bf16 autocast ones on a GPU)."""
    model = create_model("einet", preset=preset, **random_init("einet")).eval().to(device)
    batch = to_device(example_batch(model), torch.device(device))
    runs = {"fp32": module_times(model, batch, repeat, autocast=False)}
    if device.startswith("cuda"):
        runs["autocast bf16"] = module_times(model, batch, repeat, autocast=True)
    where = torch.cuda.get_device_name(device) if device.startswith("cuda") else (platform.processor() or "CPU")
    return {"preset": preset, "device": device, "where": where, "threads": torch.get_num_threads(), "runs": runs}


def markdown(result: dict) -> str:
    runs = result["runs"]
    header = ["module", *(f"{name} ms ({result['device']})" for name in runs), "paper ms (A100)"]
    lines = [f"Table IV: EINet runtime per frame, preset {result['preset']}, batch 1, {result.get('where', '')}, "
             f"{result.get('threads', '?')} torch threads", "",
             "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += [f"| {name} | " + " | ".join(f"{runs[r][name]:.1f}" for r in runs) + f" | {PAPER_MS[name]:.2f} |"
              for name in PAPER_MS]
    return "\n".join(lines) + "\n"
