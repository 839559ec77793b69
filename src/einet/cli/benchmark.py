"""`einet benchmark build|stats|evaluate`: the NUSC-PR benchmark."""

from __future__ import annotations

import json

from ..nuscenes.schema import LOCATIONS
from .common import add_dataroot_args


def register(sub) -> None:
    p = sub.add_parser("benchmark", help="NUSC-PR: build splits, show their statistics, evaluate descriptors",
                       description="The NUSC-PR place-recognition benchmark (paper Alg. 1 and 2).")
    cmds = p.add_subparsers(dest="benchmark_command", metavar="STEP", required=True)

    b = cmds.add_parser("build", help="build supervised or self-supervised splits for the four locations",
                        description="Build a NUSC-PR split and write it as JSON with a manifest of every "
                                    "parameter, the counts and a content hash. Defaults are the paper's.")
    add_dataroot_args(b)
    b.add_argument("--scheme", choices=["supervised", "self-supervised"], default="supervised")
    b.add_argument("--protocol", choices=["paper", "strict"], default="paper",
                   help="paper: as the released scripts (database from all dates); strict: database only "
                        "from before the date threshold, so no test query is matched by its own drive")
    b.add_argument("--locations", nargs="+", default=list(LOCATIONS), choices=list(LOCATIONS), metavar="LOC")
    b.add_argument("--seed", type=int, default=1)
    b.add_argument("--distance-interval", type=float, default=1.0, help="database spacing, m (default: 1)")
    b.add_argument("--positive-distance", type=float, default=9.0, help="ground truth radius, m (default: 9)")
    b.add_argument("--negative-distance", type=float, default=18.0, help="negatives beyond, m (default: 18)")
    b.add_argument("--positives", type=int, default=2, help="positives per training query (default: 2)")
    b.add_argument("--negatives", type=int, default=4, help="negatives per training query (default: 4)")
    b.add_argument("--sigma-neg", type=int, default=6, help="self-supervised negative gap, keyframes (default: 6)")
    b.add_argument("--date-threshold", action="append", default=[], metavar="LOC=DAYS",
                   help="per-location date threshold (defaults: bs 105, son 50, sq 105, shv 50 days)")
    b.add_argument("--val-ratio", type=float, default=0.25)
    b.add_argument("--ss-split", choices=["date", "random"], default="date",
                   help="self-supervised test scenes: by date (paper) or a seeded 150/850 draw (released default)")
    b.add_argument("--ss-date-threshold", type=float, default=105.0)
    b.add_argument("--out", required=True, help="folder to write the split to")
    b.set_defaults(func=run_build)

    s = cmds.add_parser("stats", help="counts per location and set, and a PNG map of one location",
                        description="Print the counts table of a split; with --png, draw one location's "
                                    "database and queries.")
    s.add_argument("--split", required=True)
    s.add_argument("--png", help="PNG to write (a map of --location)")
    s.add_argument("--location", default=None, choices=list(LOCATIONS), help="default: the split's first")
    s.set_defaults(func=run_stats)

    e = cmds.add_parser("evaluate", help="AR@N and F1max of any descriptors (.npz of tokens -> vectors)",
                        description="Evaluate descriptors of any method on a split. The .npz holds 'tokens' "
                                    "(sample tokens) and 'descriptors' (N x D); exact L2 retrieval (faiss).")
    e.add_argument("--split", required=True)
    e.add_argument("--descriptors", required=True)
    e.add_argument("--set", default="test", choices=["test", "val"], dest="query_set")
    e.add_argument("--n", type=int, nargs="+", default=[1, 5, 10, 20], help="the N of AR@N (default: 1 5 10 20)")
    e.add_argument("--out", help="write the result as JSON here (Markdown goes to stdout)")
    e.set_defaults(func=run_evaluate)


def run_build(args) -> int:
    from ..benchmark import SplitConfig, build
    from ..errors import EINetError

    thresholds = SplitConfig().date_thresholds
    abbr = {"bs": "boston-seaport", "son": "singapore-onenorth", "sq": "singapore-queenstown",
            "shv": "singapore-hollandvillage"}
    for item in args.date_threshold:
        loc, _, days = item.partition("=")
        loc = abbr.get(loc, loc)
        try:
            thresholds[loc] = float(days)
        except ValueError:
            raise EINetError(f"--date-threshold {item!r}: expected LOC=DAYS, e.g. bs=105") from None
        if loc not in LOCATIONS:
            raise EINetError(f"--date-threshold {item!r}: unknown location {loc!r}")
    cfg = SplitConfig(scheme=args.scheme, protocol=args.protocol, locations=tuple(args.locations), seed=args.seed,
                      distance_interval=args.distance_interval, positive_distance=args.positive_distance,
                      negative_distance=args.negative_distance, n_positives=args.positives,
                      n_negatives=args.negatives, sigma_neg=args.sigma_neg, date_thresholds=thresholds,
                      val_ratio=args.val_ratio, ss_split=args.ss_split, ss_date_threshold=args.ss_date_threshold)
    manifest = build(args.dataroot, args.version, cfg, args.out)
    from ..benchmark.stats import counts_table

    print(counts_table(args.out))
    print(f"\nwritten {args.out} (content sha256 {manifest['content_sha256'][:16]})")
    return 0


def run_stats(args) -> int:
    from ..benchmark.files import load_manifest
    from ..benchmark.stats import counts_table, split_map

    print(counts_table(args.split))
    if args.png:
        location = args.location or load_manifest(args.split)["config"]["locations"][0]
        print(f"\nwritten {split_map(args.split, location, args.png)}")
    return 0


def run_evaluate(args) -> int:
    from ..benchmark.evaluate import evaluate_split, markdown_table
    from ..io import write_json

    result = evaluate_split(args.split, args.descriptors, args.query_set, tuple(args.n))
    print(markdown_table(result))
    if args.out:
        write_json(args.out, result)
        print(f"\nwritten {args.out}")
    else:
        print("\n" + json.dumps(result["locations"]))
    return 0
