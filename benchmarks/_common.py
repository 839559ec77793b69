"""Helpers shared by the benchmarks: machine description, result tables, JSON output, subprocess timing."""

from __future__ import annotations

import contextlib
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"


def machine() -> dict:
    return {"python": platform.python_version(), "platform": platform.platform(), "cpus": os.cpu_count(),
            "processor": platform.processor() or platform.machine()}


def print_table(title: str, header: list[str], rows: list[list]) -> None:
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows)]
    print(f"\n{title}")
    print("| " + " | ".join(h.ljust(w) for h, w in zip(header, widths)) + " |")
    print("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    for row in rows:
        print("| " + " | ".join(str(x).ljust(w) for x, w in zip(row, widths)) + " |")


def save(name: str, payload: dict, out: Path | None = None) -> Path:
    """Write payload, with the machine's description, to `out` or benchmarks/results/NAME.json."""
    from einet.io import write_json

    RESULTS.mkdir(exist_ok=True)
    path = out or RESULTS / f"{name}.json"
    write_json(path, {"machine": machine(), **payload})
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
