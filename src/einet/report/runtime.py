"""EINet's runtime per module, in the layout of the paper's Table IV (ms per frame, inference).

Image encoder (ResNet), image decoder (CVT blocks + depth decoder), pseudo-depth transform, OT-C, OT-L,
cross-modal transformer. Forward hooks on the model's own modules time its real forward pass, so the table
cannot drift from the model; the median over `repeat` runs after one warm-up. The paper's A100 figures are
kept beside for reference.
"""

from __future__ import annotations

import contextlib
import time

import numpy as np
import torch

PAPER_MS = {"image encoder": 5.14, "image decoder (CVT + decoder)": 58.23, "pseudo depth -> range image": 114.70,
            "OT-C": 2.14, "OT-L": 1.39, "cross-modal transformer": 3.96, "total": 186.48}
# Each stage runs from the first module's input to the last module's output, in the model's forward order.
STAGES = {"image encoder": ("camera.stem", "camera.layers.3"),
          "image decoder (CVT + decoder)": ("camera.cross_view.0", "camera.decoder"),
          "pseudo depth -> range image": ("pseudo_depth", "pseudo_depth"),
          "OT-C": ("ot_camera", "ot_camera"), "OT-L": ("ot_lidar", "ot_lidar"),
          "cross-modal transformer": ("fusion", "fusion")}


def module_times(model, batch: dict, repeat: int = 5, autocast: bool = False) -> dict[str, float]:
    device = batch["images"].device
    sync = torch.cuda.synchronize if device.type == "cuda" else (lambda: None)
    modules = dict(model.named_modules())
    started: dict[str, float] = {}
    run: dict[str, float] = {}

    def start(name):
        def hook(module, args):
            sync()
            started[name] = time.perf_counter()
        return hook

    def stop(name):
        def hook(module, args, output):
            sync()
            run[name] = run.get(name, 0.0) + (time.perf_counter() - started[name]) * 1000
        return hook

    handles = []
    for name, (first, last) in STAGES.items():
        handles.append(modules[first].register_forward_pre_hook(start(name)))
        handles.append(modules[last].register_forward_hook(stop(name)))
    timings: dict[str, list] = {k: [] for k in PAPER_MS}
    ctx = torch.autocast(device.type, dtype=torch.bfloat16) if autocast else contextlib.nullcontext()
    try:
        with torch.no_grad(), ctx:
            for i in range(repeat + 1):
                run.clear()
                sync()
                t = time.perf_counter()
                model(batch)
                sync()
                if i == 0:
                    continue  # warm-up
                for name in STAGES:
                    timings[name].append(run[name])
                timings["total"].append((time.perf_counter() - t) * 1000)
    finally:
        for h in handles:
            h.remove()
    return {k: float(np.median(v)) for k, v in timings.items()}
