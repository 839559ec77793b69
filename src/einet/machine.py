"""What this machine offers: the cores a process may use, how many of them load data by default, and what a
run's digits may depend on.

Torch-free at import, so that the command-line parser can print the default without importing torch
(`float_environment` imports it when called)."""

from __future__ import annotations

import os
import platform

from .errors import EINetError


def usable_cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def default_workers() -> int:
    """$EINET_WORKERS where set (a machine's own choice, once for every command), else one loading process
    per core this process may use but one (the training process's), at most 8."""
    value = os.environ.get("EINET_WORKERS")
    if value is None:
        return max(1, min(8, usable_cores() - 1))
    if not value.isdigit():
        raise EINetError(f"EINET_WORKERS={value!r}: expected a number of loading processes (0 or more)")
    return int(value)


def pool_workers() -> int:
    """$EINET_WORKERS where set, else one process per core this process may use (at most 8): for the pools of
    `einet synth` and `einet preprocess`, whose parent only waits for them."""
    return default_workers() if "EINET_WORKERS" in os.environ else min(8, usable_cores())


def float_environment() -> dict:
    """What a CPU run's digits can depend on besides its seed and inputs: torch's version and the instruction
    set its kernels use (AVX2 and AVX-512 kernels may reduce in other orders), recorded beside a study's
    numbers so that two rounds' can be compared."""
    import torch

    return {"torch": str(torch.__version__), "cpu_capability": torch.backends.cpu.get_cpu_capability(),
            "processor": platform.processor() or platform.machine(), "cores": usable_cores()}
