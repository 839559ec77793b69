"""`einet experiments --budget NAME`: the paper's Tables I-IV and Fig. 3 at a budget, in one report folder."""

from __future__ import annotations

from pathlib import Path

from .common import add_jobs_arg, add_workers_arg
from .options import add_override_arg, comma_list, parse_overrides


def register(sub) -> None:
    from ..experiments.budgets import BUDGETS, TABLES

    about = "; ".join(f"{name}: {', '.join(b.tables)} on {b.world or 'your --dataroot'}, seeds "
                      f"{','.join(map(str, b.seeds))}, {b.protocol} protocol" for name, b in BUDGETS.items())
    p = sub.add_parser("experiments", help="run the paper's experiments (Tables I-IV, Fig. 3) at a budget",
                       description="Build the NUSC-PR splits, preprocess, train every row of the budget's tables "
                                   "for each of its seeds, score them beside the training-free floor and write "
                                   "OUT/report.md: Tables I and II (learning.*), Fig. 3 "
                                   "(learning-self-supervised.*), Table III (generalisation.*), the paper-protocol "
                                   "rescoring (protocol.*), Table IV (table4.md) and the verdict on the paper's "
                                   f"claims (verdict.md). Budgets: {about}. Every run and score is reused while "
                                   "current: a second call, or one stopped and started again, continues.")
    p.add_argument("--budget", choices=tuple(BUDGETS), default="study", help="the budget (default: study)")
    p.add_argument("--work", type=Path, default=None,
                   help="the working folder: world, splits, caches, runs, scores (default: data/<budget>; the "
                        "study's is data/learning)")
    p.add_argument("--out", type=Path, default=None, help="report folder (default: WORK/report)")
    p.add_argument("--dataroot", type=Path, default=None,
                   help="the data, for a budget that makes no world (paper: a nuScenes copy)")
    p.add_argument("--version", default=None,
                   help="table folder inside the dataroot, as nuscenes-devkit's `version` (default: the dataroot's "
                        "one v1.0-* folder)")
    p.add_argument("--tables", type=comma_list(unique=True), default=None, metavar="A,B,...",
                   help=f"only these tables, among {', '.join(TABLES)} (default: the budget's)")
    p.add_argument("--pretrained", default=None, metavar="imagenet|none|PATH",
                   help="initialisation of every image encoder: imagenet (torchvision's weights from torch's cache; "
                        "never downloaded), none (random) or a state-dict file (default: the preset's, ImageNet for "
                        "paper, random for cpu and tiny)")
    add_override_arg(p, "change a config field of every row's model that has it")
    add_jobs_arg(p)
    add_workers_arg(p, pool=True)
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def run(args) -> int:
    from dataclasses import replace

    from ..errors import EINetError
    from ..experiments.budgets import budget
    from ..experiments.run import Where, run_budget

    chosen = budget(args.budget)
    if args.tables is not None:
        chosen = chosen.with_tables(args.tables)
    if args.overrides or args.pretrained:
        chosen = replace(chosen, overrides=parse_overrides(args.overrides), pretrained=args.pretrained)
    if chosen.world is None and args.dataroot is None:
        raise EINetError(f"--budget {args.budget} makes no world: give the data with --dataroot DIR")
    if chosen.world is not None and args.dataroot is not None:
        raise EINetError(f"--budget {args.budget} makes its own world ({chosen.world}) in WORK/world; "
                         "--dataroot is for the paper budget")
    work = args.work or Path("data/learning" if args.budget == "study" else f"data/{args.budget}")
    where = Where(work, args.out or work / "report", args.dataroot, args.version or "v1.0-trainval", args.jobs,
                  args.workers)
    result = run_budget(chosen, where, progress=not args.quiet)
    for text in result["sections"].values():
        print(text)
    times = ", ".join(f"{name} {minutes:.1f} min" for name, minutes in result["minutes"].items())
    print(f"written {where.out}/report.md ({times})")
    return 0
