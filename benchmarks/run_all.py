"""Run every benchmark (speed and memory against a reference, each printing its table and writing
benchmarks/results/<name>.json), or only some: `python benchmarks/run_all.py [--only loader,map_scale]`."""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
# gpu_check.py is the prepared command for a machine with a GPU (on a CPU it runs its small variant).
BENCHMARKS = ("reader_vs_devkit", "nuscpr_build", "synth_throughput", "preprocess_speed", "preprocess_end_to_end",
              "einet_runtime", "train_step", "loader", "map_scale", "localize_latency", "gpu_check")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--only", default="", metavar="A,B,...", help=f"among {', '.join(BENCHMARKS)}")
    args = parser.parse_args(argv)
    names = [n for n in args.only.split(",") if n] or list(BENCHMARKS)
    unknown = sorted(set(names) - set(BENCHMARKS))
    if unknown:
        parser.error(f"unknown benchmark(s) {unknown}; choose among {', '.join(BENCHMARKS)}")
    failed = [name for name in names if subprocess.call([sys.executable, str(HERE / f"{name}.py")]) != 0]
    if failed:
        print(f"failed: {failed}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
