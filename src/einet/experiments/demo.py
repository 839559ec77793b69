"""`einet demo`: the whole pipeline on the synthetic `small` world in about 15 minutes on a 2-core CPU.

The `demo` budget (budgets.py) of `einet experiments`: generates the world's boston-seaport, the only location
Table I uses (reused when it exists), builds NUSC-PR (strict protocol: under the paper's, a test query's own
drive sits in the database and every method, even the training-free ones, is near 100 % on the synthetic
world), preprocesses, trains OverlapTransformer (tiny preset), LCPR, EINet and EINet+ (CPU presets, as the
learning study trains them) for a fixed budget, scores them with EINet's untrained initialisation and the
training-free descriptors as a floor, and prints Table I with AR@1 by condition. A second run reuses the
world, the split, the cache, the finished runs and every score still current.
"""

from __future__ import annotations

from pathlib import Path

from .budgets import budget
from .run import Where, run_budget


def run_demo(out: str | Path = "data/demo", workers: int = -1, progress: bool = True, jobs: int = -1) -> dict:
    """WORK = OUT (world, split, cache, runs), the report in OUT/report; run_budget's result."""
    out = Path(out)
    return run_budget(budget("demo"), Where(out, out / "report", jobs=jobs, workers=workers), progress)
