"""`einet evaluate`: a trained run on a NUSC-PR split (AR@1/5/10/20, F1max, JSON, Markdown, PNG)."""

from __future__ import annotations

from .common import add_dataroot_args, add_workers_arg


def register(sub) -> None:
    p = sub.add_parser("evaluate", help="evaluate a training run's checkpoint on a NUSC-PR split",
                       description="Compute descriptors of the database and the queries with a run's checkpoint "
                                   "(the latest by default) and write AR@N, F1max, the descriptors and a figure "
                                   "of retrievals to RUN/eval-<set>/ (or --out).")
    add_dataroot_args(p)
    p.add_argument("--run", required=True, help="run folder written by einet train")
    p.add_argument("--split", required=True, help="NUSC-PR split folder (the run's own, or another one)")
    p.add_argument("--queries", default="test", choices=["test", "val"], dest="query_set",
                   help="query set (default: test)")
    p.add_argument("--epoch", type=int, default=None, help="checkpoint epoch (default: the latest)")
    p.add_argument("--out", default=None, help="output folder (default RUN/eval-<set>; give one per epoch to "
                   "keep the scores of several)")
    p.add_argument("--degrade", default="", metavar="ITEM,...",
                   help="degrade the queries' sensors (the database stays clean): no-lidar, no-cameras, "
                        "no-camera:CAM_FRONT (any camera), dark:F (images x F), noise:S (Gaussian, std S of 0..1); "
                        "written to RUN/eval-<set>-<degrade> by default")
    p.add_argument("--swap", default="", metavar="KEY,...",
                   help="replace these inputs of every query by those of a frame at least 100 m away (the database "
                        "stays clean): a batch key (images, lidar_range, calib, ...), a channel (lidar_range:range, "
                        "lidar_range:rgb, lidar_range:visible) or a model's intermediate (EINet: pseudo_range); "
                        "what the descriptor loses is what it used; written to RUN/eval-<set>-swap-<keys>")
    add_workers_arg(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..benchmark.evaluate import markdown_table
    from ..evaluate.run import Evaluation, evaluate_run
    from ..evaluate.swap import parse_swaps
    from ..runs import Run, RunData

    swaps = parse_swaps(args.swap)
    ev = Evaluation(args.query_set, degrade=args.degrade, swap=swaps, workers=args.workers)  # bad items refused
    out = args.out or Run(args.run).eval_dir(ev.folder())
    data = RunData(args.dataroot, args.version, args.split, Run(args.run).trained_cache())
    result = evaluate_run(args.run, data, ev, args.epoch, out=out)
    print(markdown_table(result))
    print(f"\nwritten {out}/")
    return 0
