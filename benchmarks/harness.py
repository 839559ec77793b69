"""The benchmarks' one harness: how a figure is timed, the machine it ran on, the table it prints, the JSON it
writes (benchmarks/results/<name>.json, schema below), and worlds made for a run.

Every result file holds {"schema": SCHEMA, "benchmark": NAME, "machine": {python, platform, cpus,
processor}, ...the benchmark's own figures}; tests/test_benchmarks.py checks the committed ones.
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"
SCHEMA = "einet-benchmark/1"
MACHINE_KEYS = ("python", "platform", "cpus", "processor")


def machine() -> dict:
    return {"python": platform.python_version(), "platform": platform.platform(), "cpus": os.cpu_count(),
            "processor": platform.processor() or platform.machine()}


def timed(fn, repeat: int, warmup: int = 1, sync=None) -> list[float]:
    """Seconds of each of `repeat` calls of fn() after `warmup` untimed ones; `sync()` (e.g. a CUDA
    synchronise) runs before each clock reading, so asynchronous work is counted where it happens."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        if sync is not None:
            sync()
        start = time.perf_counter()
        fn()
        if sync is not None:
            sync()
        times.append(time.perf_counter() - start)
    return times


def median_ms(fn, repeat: int, warmup: int = 1, sync=None) -> float:
    """The median of `timed` in milliseconds."""
    return 1000 * float(np.median(timed(fn, repeat, warmup, sync)))


@contextlib.contextmanager
def stopwatch():
    """`with stopwatch() as clock: ...` then clock["seconds"]: the wall time of one block."""
    clock = {"seconds": 0.0}
    start = time.perf_counter()
    try:
        yield clock
    finally:
        clock["seconds"] = time.perf_counter() - start


def print_table(title: str, header: list[str], rows: list[list]) -> None:
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows)]
    print(f"\n{title}")
    print("| " + " | ".join(h.ljust(w) for h, w in zip(header, widths)) + " |")
    print("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    for row in rows:
        print("| " + " | ".join(str(x).ljust(w) for x, w in zip(row, widths)) + " |")


def save(name: str, payload: dict, out: Path | None = None) -> Path:
    """Write payload in the schema to `out` or benchmarks/results/NAME.json."""
    from einet.io import write_json

    path = out or RESULTS / f"{name}.json"
    write_json(path, {"schema": SCHEMA, "benchmark": name, "machine": machine(), **payload})
    return path


@contextlib.contextmanager
def dataroot_or_world(dataroot: str | None, preset: str, **generate_kwargs):
    """The given dataroot, or a synthetic world generated into a temporary folder for this run."""
    if dataroot is not None:
        yield dataroot
        return
    from einet.synth import generate

    with tempfile.TemporaryDirectory() as tmp:
        generate(tmp, preset, progress=False, **generate_kwargs)
        yield tmp


def measure_in_subprocess(code: str) -> dict:
    """Run `code` in a fresh interpreter (so peak memory is its own); it must print one JSON line."""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])
