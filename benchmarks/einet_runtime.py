"""EINet runtime per module, the paper's Table IV layout (ms per frame, batch 1, inference).

Image encoder (ResNet), image decoder (CVT blocks + depth decoder), pseudo-depth transform, OT-C, OT-L,
cross-modal transformer (CMT), total (`einet.experiments.runtime`, which `einet experiments` also writes as
Table IV). The paper's A100 figures are printed beside ours for reference: its decoder 58.23, encoder 5.14,
OT-C 2.14, OT-L 1.39, CMT 3.96, transform 114.70, total 186.48 ms.
On a GPU (--device cuda) both fp32 and autocast (bf16) are timed.

    python benchmarks/einet_runtime.py [--preset paper] [--device cpu|cuda] [--repeat 5]
"""

from __future__ import annotations

import argparse

from harness import print_table, save


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--preset", default="paper")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args(argv)
    from einet.experiments.runtime import einet_runtime
    from einet.report.runtime import PAPER_MS

    result = einet_runtime(args.preset, args.device, args.repeat)
    runs = result["runs"]
    header = ["module"] + [f"{name} ms ({args.device})" for name in runs] + ["paper ms (A100)"]
    rows = [[name] + [f"{runs[r][name]:.1f}" for r in runs] + [f"{PAPER_MS[name]:.2f}"] for name in PAPER_MS]
    print_table(f"EINet runtime per frame, preset {args.preset}, batch 1, torch threads {result['threads']}",
                header, rows)
    path = save(f"einet_runtime_{args.preset}_{args.device.replace(':', '')}",
                {k: result[k] for k in ("preset", "device", "runs")})
    print(f"\nwritten {path}")
    return runs


if __name__ == "__main__":
    main()
