"""EINet runtime per module, the paper's Table IV layout (ms per frame, batch 1, inference).

Image encoder (ResNet), image decoder (CVT blocks + depth decoder), pseudo-depth transform, OT-C, OT-L,
cross-modal transformer (CMT), total. The paper's A100 figures are printed beside ours for reference: its
decoder 58.23, encoder 5.14, OT-C 2.14, OT-L 1.39, CMT 3.96, transform 114.70, total 186.48 ms.
On a GPU (--device cuda) both fp32 and autocast (bf16) are timed.

    python benchmarks/einet_runtime.py [--preset paper] [--device cpu|cuda] [--repeat 5]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import print_table, save  # noqa: E402

PAPER_MS = {"image encoder": 5.14, "image decoder (CVT + decoder)": 58.23, "pseudo depth -> range image": 114.70,
            "OT-C": 2.14, "OT-L": 1.39, "cross-modal transformer": 3.96, "total": 186.48}


def module_times(model, batch, device: str, repeat: int, autocast: bool) -> dict:
    from einet.preprocess.pseudo import pseudo_depth_range_image

    sync = torch.cuda.synchronize if device.startswith("cuda") else (lambda: None)
    cam = model.camera
    timings = {k: [] for k in PAPER_MS}
    ctx = torch.autocast(device.split(":")[0], dtype=torch.bfloat16) if autocast else torch.autocast("cpu",
                                                                                                    enabled=False)
    with torch.no_grad(), ctx:
        for i in range(repeat + 1):
            marks = [time.perf_counter()]

            def mark(marks=marks):
                sync()
                marks.append(time.perf_counter())

            images = batch["images"]
            v = images.shape[1]
            feats = cam.encode(images)
            mark()
            depth = cam.decode(feats, v)
            mark()
            pseudo = pseudo_depth_range_image(depth, batch["calib"]["intrinsics"], batch["calib"]["cam_to_lidar"],
                                              model.pseudo_spec)
            mark()
            tc = model.ot_camera(model._columns(pseudo))
            mark()
            lidar = batch["lidar_range"] if model.cfg.appearance else batch["lidar_range"][:, :1]
            tl = model.ot_lidar(model._columns(lidar))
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


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--preset", default="paper")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args(argv)
    from einet.models import create_model
    from einet.models.summary import example_batch

    model = create_model("einet", preset=args.preset).eval().to(args.device)
    batch = example_batch(model)
    batch = {k: (v.to(args.device) if isinstance(v, torch.Tensor) else
                 {kk: vv.to(args.device) for kk, vv in v.items()} if isinstance(v, dict) else v)
             for k, v in batch.items()}
    runs = {"fp32": module_times(model, batch, args.device, args.repeat, autocast=False)}
    if args.device.startswith("cuda"):
        runs["autocast bf16"] = module_times(model, batch, args.device, args.repeat, autocast=True)
    header = ["module"] + [f"{name} ms ({args.device})" for name in runs] + ["paper ms (A100)"]
    rows = [[name] + [f"{runs[r][name]:.1f}" for r in runs] + [f"{PAPER_MS[name]:.2f}"] for name in PAPER_MS]
    print_table(f"EINet runtime per frame, preset {args.preset}, batch 1, torch threads {torch.get_num_threads()}",
                header, rows)
    path = save(f"einet_runtime_{args.preset}_{args.device.replace(':', '')}", {"preset": args.preset,
                                                                               "device": args.device, "runs": runs})
    print(f"\nwritten {path}")
    return runs


if __name__ == "__main__":
    main()
