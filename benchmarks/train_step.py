"""Training step cost per model and preset: milliseconds of forward and of backward for one step of the
paper's batch (1 query + 2 positives + 4 negatives = 7 frames), the model's own loss, on this CPU.

Random inputs of the shapes each model reads (`einet.models.summary.example_batch`); the median of --repeat
steps after one untimed step. A model with a warm-up stage (EINet) gets a second row: one step of it, on
one frame (`einet train --warmup-steps`). What the learning study's budgets are sized from.

    python benchmarks/train_step.py [--models ot,lcpr,einet] [--presets tiny,cpu] [--repeat 5]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from harness import print_table, save


def step_times(name: str, preset: str, repeat: int, warmup: bool = False) -> dict:
    from einet.models import create_model
    from einet.models.summary import example_batch

    torch.manual_seed(0)
    model = create_model(name, preset=preset)
    model.train()
    batch = example_batch(model, frames=7)
    params = [p for p in model.parameters() if p.requires_grad]
    if warmup:
        batch = {k: batch[k][:1] for k in model.warmup_inputs}
    forward, backward = [], []
    for i in range(repeat + 1):
        t0 = time.perf_counter()
        if warmup:
            loss = model.warmup_loss(batch)
        else:
            loss = model.training_loss(model(batch), batch, 2, 4, torch.Generator().manual_seed(i))["total"]
        t1 = time.perf_counter()
        for p in params:
            p.grad = None
        loss.backward()
        t2 = time.perf_counter()
        if i:  # the first step warms up the allocator and the kernels
            forward.append(t1 - t0)
            backward.append(t2 - t1)
    f, b = float(np.median(forward)) * 1000, float(np.median(backward)) * 1000
    return {"model": name, "preset": preset, "stage": "warm-up, 1 frame" if warmup else "full", "forward_ms": f,
            "backward_ms": b, "step_ms": f + b, "parameters": sum(p.numel() for p in model.parameters())}


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--models", default="ot,lcpr,einet", help="comma-separated registered models")
    parser.add_argument("--presets", default="tiny,cpu", help="comma-separated presets")
    parser.add_argument("--repeat", type=int, default=5, help="timed steps per model and preset")
    args = parser.parse_args(argv)
    from einet.models import create_model, model_class

    rows, results = [], []
    for name in args.models.split(","):
        for preset in (p for p in args.presets.split(",") if p in model_class(name).presets):
            for warmup in (False, True) if create_model(name, preset=preset).warmup else (False,):
                r = step_times(name, preset, args.repeat, warmup)
                results.append(r)
                rows.append([name, preset, r["stage"], f"{r['parameters']:,}", f"{r['forward_ms']:.0f}",
                             f"{r['backward_ms']:.0f}", f"{r['step_ms']:.0f}"])
    base = {r["model"]: r["step_ms"] for r in results if r["preset"] == "tiny" and r["stage"] == "full"}
    for row, r in zip(rows, results):
        row.append(f"{base[r['model']] / r['step_ms']:.1f}x" if r["model"] in base else "")
    print_table(f"Training step, 7 frames, {torch.get_num_threads()} torch threads (ms)",
                ["model", "preset", "stage", "parameters", "forward", "backward", "step", "vs tiny"], rows)
    payload = {"threads": torch.get_num_threads(), "results": results}
    print(f"\nwritten {save('train_step', payload)}")
    return payload


if __name__ == "__main__":
    main()
