"""Run every benchmark in turn (each prints its table and writes benchmarks/results/<name>.json)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
BENCHMARKS = ["reader_vs_devkit.py", "nuscpr_build.py", "synth_throughput.py", "world_difficulty.py",
              "preprocess_speed.py", "preprocess_end_to_end.py", "einet_runtime.py", "map_scale.py",
              "localize_latency.py", "loader.py"]

if __name__ == "__main__":
    failed = [name for name in BENCHMARKS if subprocess.call([sys.executable, str(HERE / name)]) != 0]
    if failed:
        sys.exit(f"failed: {failed}")
