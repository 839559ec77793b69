"""`einet study learning|attribution|logs|verdict|init|camera-depth|loss-scale|figures`: the research studies behind
docs/learning.md, on the experiments' machinery (the paper's tables at the study's budget are `einet experiments
--budget study`)."""

from __future__ import annotations

from pathlib import Path

from .common import add_jobs_arg, add_workers_arg
from .options import comma_list

WORK = "data/learning"


def _work_arg(p) -> None:
    p.add_argument("--work", type=Path, default=Path(WORK),
                   help=f"the study's folder: world, split, caches, runs, scores (default: {WORK})")


def register(sub) -> None:
    from ..experiments.budgets import SCHEDULES, SCHEMES
    from ..experiments.variants import VARIANTS

    p = sub.add_parser("study", help="the learning study and its probes (docs/learning.md)",
                       description="Research studies on the `medium` synthetic world: what the models learn, "
                                   "what they score untrained, what EINet's camera branch gives. Each reuses the "
                                   "study's folder (--work): nothing is made twice.")
    cmds = p.add_subparsers(dest="study_command", metavar="STUDY", required=True)
    s = cmds.add_parser("learning", help="train every row for every seed; the table, the targets, the curves",
                        description="Train OT, LCPR, EINet, EINet-rL, EINet-rC and EINet+ (or variants) on the "
                                    "medium world's strict split, three seeds each, one recipe; score the last epoch "
                                    "on the test queries beside the training-free floor. Writes "
                                    "OUT/learning[-TAG].{json,md,png}. Stopped and started again, it continues.")
    _work_arg(s)
    s.add_argument("--out", type=Path, default=None, help="report folder (default: WORK/report)")
    s.add_argument("--seeds", type=comma_list(int, unique=True), default=(0, 1, 2), metavar="A,B,...",
                   help="seeds (comma-separated; default: 0,1,2)")
    s.add_argument("--models", type=comma_list(unique=True), default=tuple(SCHEDULES), metavar="A,B,...",
                   help=f"rows: models or variants ({', '.join(VARIANTS)}) (comma-separated; default: "
                        f"{','.join(SCHEDULES)})")
    add_jobs_arg(s)
    s.add_argument("--tag", default="", help="name the report learning-TAG (a comparison of variants)")
    s.add_argument("--scheme", choices=SCHEMES, default="supervised",
                   help="train on the supervised split (Table I) or the self-supervised one (Fig. 3: runs, floor and "
                        "report learning-self-supervised[-TAG] of their own, test AR@1..25; default: supervised)")
    add_workers_arg(s, pool=True)
    s.add_argument("--quiet", action="store_true", help="no progress bars")
    s.set_defaults(func=run_learning)
    _register_probes(cmds, SCHEDULES)
    _register_readings(cmds, SCHEDULES)


def _register_probes(cmds, schedules: dict) -> None:
    i = cmds.add_parser("init", help="test AR@N of rows at their initialisation (what training adds)")
    _work_arg(i)
    i.add_argument("--models", type=comma_list(unique=True), default=("ot", "einet"), metavar="A,B,...",
                   help="rows (comma-separated; default: ot,einet)")
    i.add_argument("--seeds", type=comma_list(int, unique=True), default=(0, 1, 2), metavar="A,B,...",
                   help="seeds (comma-separated; default: 0,1,2)")
    i.add_argument("--out", type=Path, default=None, help="folder to write init.json to (default: none written)")
    i.set_defaults(func=run_init)

    c = cmds.add_parser("camera-depth", help="trained EINet runs: depth error and each branch's token spread")
    _work_arg(c)
    c.add_argument("--runs", type=comma_list(unique=True), required=True, metavar="A,B,...", help="EINet run folders")
    c.add_argument("--frames", type=int, default=32, metavar="N", help="validation queries measured (default: 32)")
    c.add_argument("--out", type=Path, default=None,
                   help="folder to write camera-depth.json to (default: none written)")
    c.set_defaults(func=run_camera_depth)

    g = cmds.add_parser("loss-scale", help="the gradient each EINet loss term sends into the camera encoder")
    _work_arg(g)
    g.add_argument("--tuples", type=int, default=8, metavar="N", help="training tuples measured (default: 8)")
    g.add_argument("--out", type=Path, default=None, help="folder to write loss-scale.json to (default: none written)")
    g.set_defaults(func=run_loss_scale)

    a = cmds.add_parser("attribution", help="trained runs scored with one input swapped: what each model uses",
                        description="Each trained run of the learning study (its last checkpoint) scores the test "
                                    "queries with one input of every query (the LiDAR range, EINet's pseudo range, "
                                    "the rendered colours, EINet+'s appearance path, the images) taken from a frame "
                                    "at least 100 m away, the database unchanged. Writes OUT/attribution.{json,md}; "
                                    "rows of other models already there (same seeds) are kept, so the table grows "
                                    "over calls.")
    _trained_runs_args(a, schedules)
    a.add_argument("--swaps", type=comma_list(unique=True), default=(), metavar="A,B,...",
                   help="only these columns, e.g. 'LiDAR range,images' (default: every input the model reads)")
    add_workers_arg(a)
    a.set_defaults(func=run_attribution)


def _trained_runs_args(p, schedules) -> None:
    """--work, --models, --seeds and --out of a command that reads the study's trained runs into a report."""
    _work_arg(p)
    p.add_argument("--models", type=comma_list(unique=True), default=tuple(schedules), metavar="A,B,...",
                   help=f"rows (comma-separated; default: {','.join(schedules)})")
    p.add_argument("--seeds", type=comma_list(int, unique=True), default=(0, 1, 2), metavar="A,B,...",
                   help="seeds (comma-separated; default: 0,1,2)")
    p.add_argument("--out", type=Path, default=None, help="report folder (default: WORK/report)")


def _register_readings(cmds, schedules: dict) -> None:
    """The commands that read what the study made: per drive, under the paper's protocol, the verdict, figures."""
    lg = cmds.add_parser("logs", help="test AR@1 per drive and its spread by condition",
                         description="AR@1 of each test drive (log) for training-free descriptors or trained rows, "
                                     "from the descriptors the study wrote, and per condition the mean, min and max "
                                     "over its drives: a condition's AR@1 is the mean of its few drives; and the "
                                     "day-minus-condition gap over every other choice of as many drives (for a "
                                     "descriptor the condition leaves unchanged, which drives were night is a draw).")
    _work_arg(lg)
    lg.add_argument("--models", type=comma_list(unique=True), default=("scan_context_lidar", "colour_layout_camera"),
                    metavar="A,B,...", help="training-free descriptors or rows (default: scan_context_lidar,"
                                            "colour_layout_camera)")
    lg.add_argument("--seed", type=int, default=0, help="the seed of the rows' runs (default: 0)")
    lg.add_argument("--out", type=Path, default=None, help="folder to write logs.json to (default: none written)")
    lg.set_defaults(func=run_logs)

    v = cmds.add_parser("verdict", help="the paper's claims against the committed results: holds, fails, or "
                                        "inside the seed spread",
                        description="Reads RESULTS/learning.json (Table I, Table II), "
                                    "RESULTS/learning-self-supervised.json (Fig. 3), RESULTS/generalisation.json "
                                    "(Table III) and RESULTS/einet_runtime.json (benchmarks/einet_runtime.py's result: "
                                    "Table IV); prints the verdict table and "
                                    "writes RESULTS/verdict.md. A result not there leaves its claims 'not measured'.")
    v.add_argument("--results", type=Path, default=Path("docs/results"), help="folder of the study's results "
                                                                               "(default: docs/results)")
    v.add_argument("--runtime", type=Path, default=None,
                   help="a result of benchmarks/einet_runtime.py, copied beside the results (default: "
                        "RESULTS/einet_runtime.json)")
    v.set_defaults(func=run_verdict)

    f = cmds.add_parser("figures", help="draw the learning curves of every learning[-TAG].json in a folder",
                        description="What `make docs` runs: RESULTS/learning[-TAG].json -> OUT/learning[-TAG].png, "
                                    "and RESULTS/generalisation.json -> OUT/generalisation.png (Table III).")
    f.add_argument("--results", type=Path, required=True, help="folder of learning[-TAG].json")
    f.add_argument("--out", type=Path, required=True, help="folder for the PNGs")
    f.set_defaults(func=run_figures)


def run_learning(args) -> int:
    from ..experiments.config import TableConfig
    from ..experiments.table import run_learning as run
    from ..experiments.table_report import markdown

    cfg = TableConfig(seeds=args.seeds, models=args.models, jobs=args.jobs, workers=args.workers, tag=args.tag,
                         scheme=args.scheme)
    payload = run(args.work, args.out or args.work / "report", cfg, progress=not args.quiet)
    print(markdown(payload))
    print("written " + ", ".join(payload["written"]))
    return 0


def _table(title: str, header: list[str], rows: list[list]) -> None:
    print(f"{title}\n\n| " + " | ".join(header) + " |\n|" + "---|" * len(header))
    for row in rows:
        print("| " + " | ".join(map(str, row)) + " |")


def _written(results, out: Path | None, name: str) -> None:
    """OUT/NAME.json, where an --out folder was given."""
    if out is not None:
        from ..io import check_output, write_json

        check_output(out, "study result")
        write_json(out / f"{name}.json", {"results": results})
        print(f"\nwritten {out / f'{name}.json'}")


def run_init(args) -> int:
    from ..experiments.rows import init_scores, recall
    from ..experiments.variants import NS, row
    from ..experiments.workspace import Workspace

    ws = Workspace(args.work)
    results = [{"model": m, "seed": s, **{f"ar@{n}": recall(result, n) for n in NS}}
               for m in args.models for s in args.seeds for result in [init_scores(ws, row(m), s)]]
    _table("The learning study's rows at their initialisation: test AR@N (%)",
           ["model", "seed", *[f"AR@{n}" for n in NS]],
           [[r["model"], r["seed"], *[f"{r[f'ar@{n}']:.1f}" for n in NS]] for r in results])
    _written(results, args.out, "init")
    return 0


def run_camera_depth(args) -> int:
    from ..experiments.learning.probes import camera_depth
    from ..experiments.workspace import Workspace

    results = camera_depth(Workspace(args.work), [Path(r) for r in args.runs], args.frames)
    _table(f"EINet's camera branch after training, {args.frames} validation queries",
           ["run", "warm-up steps", "depth abs rel", "camera token spread", "LiDAR token spread"],
           [[r["run"], r["warmup_steps"], f"{r['depth_abs_rel']:.3f}", f"{r['camera_token_spread']:.4f}",
             f"{r['lidar_token_spread']:.4f}"] for r in results])
    _written(results, args.out, "camera-depth")
    return 0


def run_loss_scale(args) -> int:
    from ..experiments.learning.probes import TERMS, loss_scale
    from ..experiments.workspace import Workspace

    results = loss_scale(Workspace(args.work), args.tuples)
    _table(f"EINet (cpu preset, initialisation) on {args.tuples} training tuples: |grad| into the camera encoder "
           "of each weighted term, and the terms' values",
           ["reduction", *[f"|grad| {t}" for t in TERMS], "|grad| triplet -> OT-L", *[f"{t} value" for t in TERMS]],
           [[red, *[f"{m[t]:.3g}" for t in TERMS], f"{m['triplet_lidar_branch']:.3g}",
             *[f"{m[t + '_value']:.3g}" for t in TERMS]] for red, m in results.items()])
    _written(results, args.out, "loss-scale")
    return 0


def run_attribution(args) -> int:
    from ..experiments.learning.attribution import attribution, joined, markdown
    from ..experiments.workspace import Workspace
    from ..io import read_json, shape_errors, write_bytes, write_json

    out = args.out or args.work / "report"
    report, fix = out / "attribution.json", "move it away to start a new report"
    previous = read_json(report, "attribution report", fix) if report.exists() else None
    new = attribution(Workspace(args.work), args.models, args.seeds, args.workers, args.swaps)
    with shape_errors(report, "attribution report", fix):
        payload = joined(previous, new)
    text = markdown(payload)
    write_json(out / "attribution.json", payload)
    write_bytes(out / "attribution.md", text.encode())
    print(text + f"\nwritten {out / 'attribution.json'}, {out / 'attribution.md'}")
    return 0


def run_logs(args) -> int:
    from ..experiments.learning.logs import descriptors_of, gap_draws, markdown, per_log, spread_by_condition
    from ..experiments.workspace import Workspace

    ws, results = Workspace(args.work), {}
    for name in args.models:
        rows = per_log(ws, descriptors_of(ws, name, args.seed))
        results[name] = {"logs": rows, "by_condition": spread_by_condition(rows),
                         "gap_draws": {c: gap_draws(rows, c) for c in ("night", "rain")}}
        print(markdown(name, rows))
    _written(results, args.out, "logs")
    return 0


def run_verdict(args) -> int:
    from ..experiments.verdict import markdown, verdicts
    from ..io import read_json, write_bytes

    def found(path: Path):
        return read_json(path, "study result") if path.is_file() else None

    rows = verdicts(found(args.results / "learning.json"), found(args.results / "learning-self-supervised.json"),
                    found(args.runtime or args.results / "einet_runtime.json"),
                    found(args.results / "generalisation.json"))
    text = markdown(rows)
    write_bytes(args.results / "verdict.md", text.encode())
    print(text + f"\nwritten {args.results / 'verdict.md'}")
    return 0


def run_figures(args) -> int:
    from ..errors import EINetError
    from ..experiments.table_report import figures
    from ..io import read_json, shape_errors

    found = sorted([*args.results.glob("learning.json"), *args.results.glob("learning-*.json")])
    if not found:
        raise EINetError(f"{args.results}: no learning.json or learning-TAG.json to draw")
    for path in found:
        with shape_errors(path, "learning-study result"):
            for drawn in figures(read_json(path, "learning-study result"), args.out, path.stem):
                print(f"written {drawn}")
    zero_shot = args.results / "generalisation.json"
    if zero_shot.is_file():  # Table III (einet experiments --tables III)
        from ..experiments.generalisation import figure

        with shape_errors(zero_shot, "generalisation result"):
            print(f"written {figure(read_json(zero_shot, 'generalisation result'), args.out / 'generalisation.png')}")
    return 0
