"""`einet experiments`: the paper's Tables I-IV and Fig. 3 on any dataroot, in one report folder."""

from __future__ import annotations

from .common import add_dataroot_args


def register(sub) -> None:
    p = sub.add_parser("experiments", help="run the paper's experiments (Tables I-IV, Fig. 3) into a report",
                       description="Build the NUSC-PR splits, preprocess, train every method of the paper's "
                                   "tables, evaluate them and write REPORT/report.md with Table I (supervised), "
                                   "Fig. 3 (self-supervised curve, PNG), Table II (ablation), Table III (other "
                                   "locations), Table IV (runtime), each also as CSV. Runs, splits and the cache "
                                   "are reused on a second call.")
    add_dataroot_args(p)
    p.add_argument("--out", required=True, help="report folder")
    p.add_argument("--preset", default="paper", help="model preset of every method (paper or tiny)")
    p.add_argument("--protocol", default="paper", choices=["paper", "strict"])
    p.add_argument("--tables", default="I,fig3,II,III,IV", help="comma-separated subset of I,fig3,II,III,IV")
    p.add_argument("--epochs", type=int, default=20)
    p.add_argument("--steps-per-epoch", type=int, default=0, help="fixed steps per epoch (default: every tuple)")
    p.add_argument("--lr", type=float, default=1e-5)
    p.add_argument("--lr-step", type=int, default=5)
    p.add_argument("--negatives", choices=("fixed", "mined"), default="fixed",
                   help="training negatives: the split's pre-sampled ones (the paper) or mined per step "
                   "(einet train --help)")
    p.add_argument("--validate", action="store_true", help="validation AR@N after every epoch")
    p.add_argument("--train-location", default="boston-seaport")
    p.add_argument("--workers", type=int, default=2, help="preprocessing processes")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..experiments import ExperimentConfig, run_experiments

    cfg = ExperimentConfig(preset=args.preset, protocol=args.protocol, tables=tuple(args.tables.split(",")),
                           epochs=args.epochs, steps_per_epoch=args.steps_per_epoch, lr=args.lr,
                           lr_step=args.lr_step, validate=args.validate, train_location=args.train_location,
                           workers=args.workers, seed=args.seed, negatives=args.negatives)
    result = run_experiments(args.dataroot, args.version, args.out, cfg, progress=not args.quiet)
    print(result["markdown"])
    print(f"written {result['root']}/report.md")
    return 0

