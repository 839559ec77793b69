"""What this machine offers: the cores a process may use, and how many of them load data by default.

Torch-free, so that the command-line parser can print the default without importing torch."""

from __future__ import annotations

import os


def usable_cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def default_workers() -> int:
    """One loading process per core this process may use, but one (the training process's), at most 8."""
    return max(1, min(8, usable_cores() - 1))
