"""EINet runtime per module, the paper's Table IV layout (ms per frame, batch 1, inference).

Image encoder (ResNet), image decoder (CVT blocks + depth decoder), pseudo-depth transform, OT-C, OT-L,
cross-modal transformer (CMT), total (`einet.report.runtime`). The paper's A100 figures are printed beside
ours for reference: its decoder 58.23, encoder 5.14, OT-C 2.14, OT-L 1.39, CMT 3.96, transform 114.70,
total 186.48 ms.
On a GPU (--device cuda) both fp32 and autocast (bf16) are timed.

    python benchmarks/einet_runtime.py [--preset paper] [--device cpu|cuda] [--repeat 5]
"""

from __future__ import annotations

import argparse

import torch
from harness import print_table, save


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--preset", default="paper")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args(argv)
    from einet.models import create_model, random_init
    from einet.models.summary import example_batch
    from einet.report.runtime import PAPER_MS, module_times
    from einet.runs import to_device

    # Timing needs no trained or ImageNet weights (nothing is downloaded): the paper preset, randomly initialised.
    model = create_model("einet", preset=args.preset, **random_init("einet")).eval().to(args.device)
    batch = to_device(example_batch(model), torch.device(args.device))
    runs = {"fp32": module_times(model, batch, args.repeat, autocast=False)}
    if args.device.startswith("cuda"):
        runs["autocast bf16"] = module_times(model, batch, args.repeat, autocast=True)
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
