"""`einet demo`: the README's main job, on the synthetic world, with no arguments."""

from __future__ import annotations

import time

from .common import add_workers_arg


def register(sub) -> None:
    p = sub.add_parser("demo", help="the whole pipeline on the synthetic `small` world (about 20 min on a CPU)",
                       description="Generate boston-seaport of the `small` synthetic world, build NUSC-PR, "
                                   "preprocess, train OverlapTransformer (tiny preset), LCPR and EINet (CPU "
                                   "presets) for a fixed budget, evaluate, and print a Table I-style table with "
                                   "EINet untrained and the training-free descriptors as a floor. A second run "
                                   "reuses everything it already made.")
    p.add_argument("--out", default="data/demo", help="working folder (default: data/demo)")
    add_workers_arg(p, pool=True)
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..experiments.demo import run_demo

    started = time.perf_counter()
    result = run_demo(args.out, workers=args.workers, progress=not args.quiet)
    print("\n" + result["markdown"])
    print(f"demo finished in {(time.perf_counter() - started) / 60:.1f} min; report in {result['root']}/")
    return 0
