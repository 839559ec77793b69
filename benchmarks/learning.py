"""The learning benchmark: what the models learn on a world dense enough to learn from, and whether the
paper's orderings hold there.

Trains OverlapTransformer, LCPR, EINet, EINet-rL and EINet-rC (their CPU presets) on the strict supervised
split of the `medium` world's boston-seaport (48 logs over 240 days, traffic), each with one schedule (below)
for every seed. Validation AR@1 after every epoch gives the learning curves; the last epoch is scored on the
test queries; the training-free descriptors, scored on the same queries, are the floor. Writes
benchmarks/results/learning.{json,md,png} and docs/learning.png. A second call reuses the world, the split,
the cache and every finished run (an interrupted run resumes), so it can be stopped and continued.

    python benchmarks/learning.py [--work data/learning] [--seeds 0,1,2] [--models ot,lcpr,einet,einet_rl,einet_rc]
"""

from __future__ import annotations

import argparse
import csv
import shutil
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import RESULTS, print_table, save  # noqa: E402

VERSION = "v1.0-trainval"
LOCATION = "boston-seaport"
NS = (1, 5, 10, 20)
# One schedule per model, sized from benchmarks/train_step.py and the cost of a validation pass (the 1,626
# database frames and 360 validation queries described anew: about 1 minute for EINet's CPU preset here, 12 s
# for OT), so that 3 seeds of every model fit the machine: OT's steps are cheap, the fusion models' cost more.
SCHEDULES = {
    "ot": dict(preset="tiny", epochs=3, steps_per_epoch=400, lr=1e-4, lr_step=2),
    "lcpr": dict(preset="cpu", epochs=2, steps_per_epoch=200, lr=1e-4, lr_step=2),
    "einet": dict(preset="cpu", epochs=2, steps_per_epoch=160, lr=1e-4, lr_step=2),
    "einet_rl": dict(preset="cpu", epochs=2, steps_per_epoch=160, lr=1e-4, lr_step=2),
    "einet_rc": dict(preset="cpu", epochs=2, steps_per_epoch=160, lr=1e-4, lr_step=2),
}
# Variants of a model for the design questions measured on this benchmark (same schedule as their model):
# the pseudo-depth image's treatment of camera points outside the LiDAR's field of view, and the losses'
# reduction (docs/learning.md).
VARIANTS = {
    "einet_clamp": ("einet", {"pseudo_outside": "clamp"}),
    "einet_wide": ("einet", {"pseudo_fov_deg": (25.0, -30.0)}),
    "einet_sum": ("einet", {"depth_reduction": "sum", "reprojection_reduction": "sum"}),
}
FLOOR = ("scan_context_lidar", "colour_layout_camera", "handcrafted_fusion")
CACHE_SIZE = (64, 96)  # EINet's CPU preset's working resolution (the others resize images at load)


def prepare(work: Path, workers: int) -> tuple[Path, Path, Path]:
    from einet.benchmark import SplitConfig, build
    from einet.preprocess.cache import CacheConfig
    from einet.preprocess.run import preprocess
    from einet.synth import generate

    world, split, cache = work / "world", work / "split", work / "cache"
    generate(world, "medium", seed=0, workers=workers, progress=True)
    if not (split / "manifest.json").is_file():
        build(world, VERSION, SplitConfig(protocol="strict", locations=(LOCATION,)), split)
    preprocess(world, VERSION, split, cache, CacheConfig(*CACHE_SIZE), workers=workers, progress=True)
    return world, split, cache


def model_of(name: str) -> tuple[str, dict]:
    """A benchmark row's model and its config overrides."""
    return VARIANTS.get(name, (name, {}))


def train_run(world: Path, split: Path, cache: Path, run: Path, name: str, seed: int) -> float:
    """Train (or finish) one run; returns the minutes its training took, as logged."""
    from einet.train.checkpoint import latest_epoch
    from einet.train.config import TrainConfig
    from einet.train.loop import train

    model, overrides = model_of(name)
    # One recipe (Adam, x0.5 decays, the split's negatives) for every model: only the model changes.
    cfg = TrainConfig(model=model, seed=seed, validate=True, recipe="paper-common", **SCHEDULES[model])
    last = latest_epoch(run)
    if last is None and run.exists():
        shutil.rmtree(run)  # died before its first checkpoint
    if last is None or last < cfg.epochs:
        train(world, VERSION, split, cache, run, cfg, resume=last is not None, progress=True, **overrides)
    return sum(float(row["seconds"]) for row in read_log(run)) / 60


def read_log(run: Path) -> list[dict]:
    with open(run / "log.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_scores(world: Path, split: Path, run: Path) -> dict:
    import msgspec

    from einet.evaluate.run import evaluate_run

    out = run / "eval-test"
    if (out / "results.json").is_file():
        return msgspec.json.decode((out / "results.json").read_bytes())
    return evaluate_run(run, split, world, VERSION, "test", out=out, ns=NS, figure=False)


def floor_scores(world: Path, split: Path, cache: Path, work: Path) -> dict:
    """Test and validation AR@N of the training-free descriptors."""
    import msgspec

    from einet.data import FrameLoader
    from einet.evaluate.run import evaluate_model
    from einet.models import create_model
    from einet.nuscenes import NuScenesReader

    loader = FrameLoader(NuScenesReader(world, VERSION), cache)
    scores = {}
    for name in FLOOR:
        for query_set in ("test", "val"):
            out = work / "floor" / f"{name}-{query_set}"
            found = out / "results.json"
            scores[name, query_set] = (msgspec.json.decode(found.read_bytes()) if found.is_file() else
                                       evaluate_model(create_model(name), name, loader, split, out, query_set, NS,
                                                      figure=False))
    return scores


def recall(result: dict, n: int) -> float:
    return float(result["locations"][LOCATION]["recall_at"][str(n)])  # already a percentage


def curve_figure(curves: dict, floor_val: dict, out: Path) -> None:
    from einet.io.figures import pyplot, save_figure

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for colour, (model, runs) in zip(colours, curves.items()):
        steps = np.array(runs[0]["steps"])
        values = np.array([r["val_ar1"] for r in runs])
        ax.plot(steps, values.mean(0), color=colour, marker="o", label=f"{model} (mean of {len(runs)} seeds)")
        ax.fill_between(steps, values.min(0), values.max(0), color=colour, alpha=0.2)
    for style, (name, value) in zip(("--", ":", "-."), floor_val.items()):
        ax.axhline(value, color="grey", linestyle=style, label=f"{name} (training-free)")
    ax.set_xlabel("training steps (tuples of 1 query + 2 positives + 4 negatives)")
    ax.set_ylabel("validation AR@1 (%)")
    ax.set_title(f"Learning curves: medium world, {LOCATION}, strict protocol\n(band: min-max over seeds)", fontsize=10)
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, out, dpi=100)


def check_targets(table: list[dict], fusion: float) -> tuple[dict, dict]:
    """The issue's targets on the table's test AR@1 (seed spread = max - min); "not measured" where a model
    they compare is not in the table."""
    mean1 = {e["model"]: float(np.mean(e["ar@1"])) for e in table}
    spread = {e["model"]: float(np.max(e["ar@1"]) - np.min(e["ar@1"])) for e in table}
    targets = {
        "seed spread of AR@1 <= 3 points": {m: s <= 3 for m, s in spread.items()},
        "EINet above LCPR and OT": (mean1["einet"] > max(mean1["lcpr"], mean1["ot"])
                                    if {"einet", "lcpr", "ot"} <= set(mean1) else "not measured"),
        "ablation order (EINet > EINet-rC > EINet-rL)": " > ".join(sorted(
            (m for m in ("einet", "einet_rc", "einet_rl") if m in mean1), key=lambda m: -mean1[m])),
        "EINet at or above the training-free fusion": mean1["einet"] >= fusion if "einet" in mean1 else "not measured",
    }
    return spread, targets


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--work", type=Path, default=Path("data/learning"), help="world, split, cache and runs")
    parser.add_argument("--seeds", default="0,1,2", help="comma-separated seeds")
    parser.add_argument("--models", default=",".join(SCHEDULES),
                        help=f"comma-separated models or variants ({', '.join(VARIANTS)})")
    parser.add_argument("--workers", type=int, default=2, help="processes for the world and the cache")
    parser.add_argument("--tag", default="", help="write learning-TAG.{json,md,png} (a comparison of variants) "
                                                  "instead of the main results and docs/learning.png")
    args = parser.parse_args(argv)
    started = time.perf_counter()
    world, split, cache = prepare(args.work, args.workers)
    prepared = time.perf_counter() - started
    seeds = [int(s) for s in args.seeds.split(",")]
    models = args.models.split(",")
    unknown = [m for m in models if model_of(m)[0] not in SCHEDULES]
    if unknown:
        parser.error(f"unknown model or variant {unknown}; choose among {', '.join([*SCHEDULES, *VARIANTS])}")
    curves, tests, minutes = {}, {}, {}
    for model in models:
        for seed in seeds:
            run = args.work / "runs" / model / f"seed{seed}"
            minutes[model, seed] = train_run(world, split, cache, run, model, seed)
            log = read_log(run)
            steps = SCHEDULES[model_of(model)[0]]["steps_per_epoch"]
            curves.setdefault(model, []).append({"seed": seed, "steps": [int(r["epoch"]) * steps for r in log],
                                                 "val_ar1": [float(r["val_ar@1"]) for r in log]})
            tests[model, seed] = test_scores(world, split, run)
    floor = floor_scores(world, split, cache, args.work)

    rows, table = [], []
    for model in models:
        ar = {n: np.array([recall(tests[model, s], n) for s in seeds]) for n in NS}
        sched = SCHEDULES[model_of(model)[0]]
        entry = {"model": model, "overrides": model_of(model)[1], "preset": sched["preset"],
                 "steps": sched["epochs"] * sched["steps_per_epoch"],
                 "train_minutes": float(np.mean([minutes[model, s] for s in seeds])),
                 **{f"ar@{n}": [float(v) for v in ar[n]] for n in NS}}
        table.append(entry)
        rows.append([model, sched["preset"], entry["steps"], f"{entry['train_minutes']:.1f}",
                     *[f"{ar[n].mean():.1f} ± {ar[n].std(ddof=1) if len(seeds) > 1 else 0:.1f}" for n in NS]])
    for name in FLOOR:
        rows.append([f"{name} (training-free)", "", "", "", *[f"{recall(floor[name, 'test'], n):.1f}" for n in NS]])
    header = ["method", "preset", "steps", "train min", *[f"AR@{n}" for n in NS]]
    queries = floor[FLOOR[0], "test"]["locations"][LOCATION]
    title = (f"Learning benchmark: test AR@N (%), mean ± std over seeds {seeds}; {queries['queries']} test queries "
             f"of {LOCATION} ({queries['queries_without_ground_truth']} without a database frame within 9 m)")
    print_table(title, header, rows)

    spread, targets = check_targets(table, recall(floor["handcrafted_fusion", "test"], 1))
    for name, value in targets.items():
        print(f"- {name}: {value}")
    floor_val = {name: recall(floor[name, "val"], 1) for name in FLOOR}
    RESULTS.mkdir(exist_ok=True)
    name = f"learning-{args.tag}" if args.tag else "learning"
    curve_figure(curves, floor_val, RESULTS / f"{name}.png")
    docs = Path(__file__).resolve().parents[1] / "docs" / f"{name}.png"
    shutil.copyfile(RESULTS / f"{name}.png", docs)
    markdown = "| " + " | ".join(header) + " |\n|" + "---|" * len(header) + "\n"
    markdown += "".join("| " + " | ".join(map(str, r)) + " |\n" for r in rows)
    (RESULTS / f"{name}.md").write_text(f"{title}\n\n{markdown}")
    payload = {"seeds": seeds, "schedules": {m: SCHEDULES[model_of(m)[0]] for m in models}, "table": table,
               "curves": curves,
               "floor": {f"{n}/{q}": {str(k): recall(r, k) for k in NS} for (n, q), r in floor.items()},
               "spread_ar1": spread, "targets": {k: v for k, v in targets.items()},
               # Runs and scores found in --work are reused: this invocation's minutes cover only what it did;
               # the training minutes (validation included) are summed from every run's log.
               "minutes_this_invocation": (time.perf_counter() - started) / 60, "minutes_preparing": prepared / 60,
               "train_minutes_sum": float(sum(minutes.values()))}
    print(f"\nwritten {save(name, payload)}, {RESULTS / f'{name}.png'}, {docs}")
    return payload


if __name__ == "__main__":
    main()
