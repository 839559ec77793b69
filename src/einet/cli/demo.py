"""`einet demo`: the README's main job, on the synthetic world, with no arguments."""

from __future__ import annotations

import time

from .common import add_jobs_arg, add_workers_arg


def register(sub) -> None:
    p = sub.add_parser("demo", help="the whole pipeline on the synthetic `small` world (about 15 min on a CPU)",
                       description="`einet experiments --budget demo`: generate boston-seaport of the `small` "
                                   "synthetic world, build NUSC-PR, preprocess, train OverlapTransformer (tiny "
                                   "preset), LCPR, EINet and EINet+ (CPU presets) for a fixed budget, evaluate, and "
                                   "print Table I with EINet untrained and the training-free descriptors as a "
                                   "floor. A second run reuses everything it already made.")
    p.add_argument("--out", default="data/demo", help="working folder; the report goes to OUT/report "
                                                      "(default: data/demo)")
    add_jobs_arg(p)
    add_workers_arg(p, pool=True)
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..experiments.demo import run_demo

    started = time.perf_counter()
    result = run_demo(args.out, workers=args.workers, progress=not args.quiet, jobs=args.jobs)
    print("\n" + result["sections"]["I"])
    print(f"demo finished in {(time.perf_counter() - started) / 60:.1f} min; report in {args.out}/report/")
    return 0
