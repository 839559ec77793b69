"""EINet's runtime per module, in the layout of the paper's Table IV (ms per frame, inference).

Image encoder (ResNet), image decoder (CVT blocks + depth decoder), pseudo-depth transform, OT-C, OT-L,
cross-modal transformer; the median over `repeat` runs after one warm-up. The paper's A100 figures are
kept beside for reference.
"""

from __future__ import annotations

import contextlib
import time

import numpy as np
import torch

PAPER_MS = {"image encoder": 5.14, "image decoder (CVT + decoder)": 58.23, "pseudo depth -> range image": 114.70,
            "OT-C": 2.14, "OT-L": 1.39, "cross-modal transformer": 3.96, "total": 186.48}


def module_times(model, batch: dict, repeat: int = 5, autocast: bool = False) -> dict[str, float]:
    from ..models.layers.overlap import pool_columns
    from ..preprocess.pseudo import pseudo_depth_range_image

    device = batch["images"].device
    sync = torch.cuda.synchronize if device.type == "cuda" else (lambda: None)
    cam, pool = model.camera, model.cfg.column_pool
    timings: dict[str, list] = {k: [] for k in PAPER_MS}
    ctx = torch.autocast(device.type, dtype=torch.bfloat16) if autocast else contextlib.nullcontext()
    with torch.no_grad(), ctx:
        for i in range(repeat + 1):
            marks = [time.perf_counter()]

            def mark(marks=marks):
                sync()
                marks.append(time.perf_counter())

            images = batch["images"]
            feats = cam.encode(images)
            mark()
            depth = cam.decode(feats, images.shape[1])
            mark()
            pseudo = pseudo_depth_range_image(depth, batch["calib"]["intrinsics"], batch["calib"]["cam_to_lidar"],
                                              model.pseudo_spec)
            mark()
            tc = model.ot_camera(pool_columns(pseudo, pool))
            mark()
            lidar = batch["lidar_range"] if model.cfg.appearance else batch["lidar_range"][:, :1]
            tl = model.ot_lidar(pool_columns(lidar, pool))
            mark()
            model.fusion(tc, tl)
            mark()
            if i == 0:
                continue  # warm-up
            steps = np.diff(marks) * 1000
            for name, ms in zip(list(PAPER_MS)[:-1], steps):
                timings[name].append(ms)
            timings["total"].append(float(steps.sum()))
    return {k: float(np.median(v)) for k, v in timings.items()}
