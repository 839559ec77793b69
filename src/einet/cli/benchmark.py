"""`einet benchmark build|stats|evaluate`: the NUSC-PR benchmark."""

from __future__ import annotations

import json

from ..benchmark.config import PROTOCOLS, SCHEMES, SplitConfig
from ..nuscenes.schema import LOCATION_ABBR, LOCATIONS
from .common import add_dataroot_args, output_in
from .options import add_config_options, comma_list, config_from_args

# SplitConfig's fields as options (types and defaults come from the dataclass).
SPLIT_HELP = {
    "scheme": "supervised (paper Alg. 1) or self-supervised (Alg. 2)",
    "protocol": "paper: as the released scripts (database from all dates); strict: database only from before "
                "the date threshold, so no test query is matched by its own drive",
    "locations": "nuScenes locations to build",
    "seed": "random seed of the positive and negative draws (the released scripts' random.seed(1))",
    "distance_interval": "database spacing, m",
    "positive_distance": "ground-truth and positive radius, m",
    "negative_distance": "negatives beyond this distance, m",
    "n_positives": "positives per training query",
    "n_negatives": "negatives per training query",
    "sigma_neg": "self-supervised: keyframes between the positives and the negatives",
    "val_ratio": "share of the queries after the date threshold that validate (the rest test)",
    "ss_split": "self-supervised test scenes: by date (the paper's text) or a seeded 150/850 draw (as the released "
                "scripts do)",
    "ss_date_threshold": "self-supervised: the date threshold in days",
}
SPLIT_CHOICES = {"scheme": SCHEMES, "protocol": PROTOCOLS, "ss_split": ("date", "random")}
# `--seed` is a training seed everywhere else (default 0); the split's draws default to the released scripts' 1.
SPLIT_NAMES = {"n_positives": "positives", "n_negatives": "negatives", "seed": "split_seed"}


def register(sub) -> None:
    p = sub.add_parser("benchmark", help="NUSC-PR: build splits, show their statistics, evaluate descriptors",
                       description="The NUSC-PR place-recognition benchmark (paper Alg. 1 and 2).")
    cmds = p.add_subparsers(dest="benchmark_command", metavar="STEP", required=True)

    b = cmds.add_parser("build", help="build supervised or self-supervised splits for the four locations",
                        description="Build a NUSC-PR split and write it as JSON with a manifest of every "
                                    "parameter, the counts and a content hash. Defaults are the paper's.")
    add_dataroot_args(b)
    add_config_options(b, SplitConfig, SPLIT_HELP, choices=SPLIT_CHOICES, names=SPLIT_NAMES)
    b.add_argument("--date-threshold", type=comma_list(), default=(), metavar="LOC=DAYS,...",
                   help="date thresholds per location, by name or abbreviation (bs, son, sq, shv); the others "
                        "keep theirs (defaults: bs 105, son 50, sq 105, shv 50 days)")
    b.add_argument("--out", required=True, help="folder to write the split to")
    b.set_defaults(func=run_build)

    s = cmds.add_parser("stats", help="counts per location and set, and a PNG map of one location",
                        description="Print the counts table of a split; with --out, draw one location's "
                                    "database and queries.")
    s.add_argument("--split", required=True, help="NUSC-PR split folder")
    s.add_argument("--out", help="folder to draw a map of --location into (OUT/<location>.png)")
    s.add_argument("--location", default=None, choices=list(LOCATIONS), help="default: the split's first")
    s.set_defaults(func=run_stats)

    e = cmds.add_parser("evaluate", help="AR@N and F1max of any descriptors (.npz of tokens -> vectors)",
                        description="Evaluate descriptors of any method on a split. The .npz holds 'tokens' "
                                    "(sample tokens) and 'descriptors' (N x D); exact L2 retrieval (faiss).")
    e.add_argument("--split", required=True, help="NUSC-PR split folder")
    e.add_argument("--descriptors", required=True, help=".npz with 'tokens' (N,) and 'descriptors' (N, D)")
    e.add_argument("--queries", default="test", choices=["test", "val"], dest="query_set",
                   help="query set (default: test)")
    e.add_argument("--n", type=comma_list(int, unique=True), default=(1, 5, 10, 20), metavar="N,...",
                   help="the N of AR@N (comma-separated; default: 1,5,10,20)")
    e.add_argument("--out", help="folder to write the result into (OUT/results.json; Markdown goes to stdout)")
    e.set_defaults(func=run_evaluate)


def run_build(args) -> int:
    from ..benchmark import build
    from ..errors import EINetError

    thresholds = SplitConfig().date_thresholds
    by_abbr = {abbr: loc for loc, abbr in LOCATION_ABBR.items()}
    for item in args.date_threshold:
        loc, _, days = item.partition("=")
        loc = by_abbr.get(loc, loc)
        if loc not in LOCATIONS:
            raise EINetError(f"--date-threshold {item!r}: unknown location {loc!r}; choose from "
                             f"{', '.join(LOCATIONS)} or {', '.join(by_abbr)}")
        try:
            thresholds[loc] = float(days)
        except ValueError:
            raise EINetError(f"--date-threshold {item!r}: expected LOC=DAYS, e.g. bs=105") from None
    cfg = config_from_args(SplitConfig, args, SPLIT_HELP, date_thresholds=thresholds)
    manifest = build(args.dataroot, args.version, cfg, args.out)
    from ..benchmark.stats import counts_table

    print(counts_table(args.out))
    print(f"\nwritten {args.out} (content sha256 {manifest['content_sha256'][:16]})")
    return 0


def run_stats(args) -> int:
    from ..benchmark.files import load_manifest
    from ..benchmark.stats import counts_table, split_map

    print(counts_table(args.split))
    if args.out:
        location = args.location or load_manifest(args.split)["config"]["locations"][0]
        print(f"\nwritten {split_map(args.split, location, output_in(args.out, location + '.png'))}")
    return 0


def run_evaluate(args) -> int:
    from ..benchmark.evaluate import evaluate_split, markdown_table
    from ..io import write_json

    out = output_in(args.out, "results.json") if args.out else None
    result = evaluate_split(args.split, args.descriptors, args.query_set, tuple(args.n))
    print(markdown_table(result))
    if out:
        write_json(out, result)
        print(f"\nwritten {out}")
    else:
        print("\n" + json.dumps(result["locations"]))
    return 0
