"""The learning benchmark: what the models learn on a world dense enough to learn from, and whether the
paper's orderings hold there.

Trains OverlapTransformer, LCPR, EINet, EINet-rL and EINet-rC (their CPU presets) on the strict supervised
split of the `medium` world's boston-seaport (48 logs over 240 days, traffic), each with one schedule (below)
for every seed. Validation AR@1 after every epoch gives the learning curves; the last epoch is scored on the
test queries; the training-free descriptors, scored on the same queries, are the floor. Runs train side by
side, one per core and one torch thread each (--jobs). Writes benchmarks/results/learning.{json,md,png} and
docs/learning.png. A second call reuses the world, the split, the cache and every finished run (an
interrupted run resumes), so it can be stopped and continued.

    python benchmarks/learning.py [--work data/learning] [--seeds 0,1,2] [--models ot,lcpr,einet,einet_rl,einet_rc]
                                  [--jobs 2]
"""

from __future__ import annotations

import argparse
import csv
import os
import shutil
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import replace
from multiprocessing import get_context
from pathlib import Path

import numpy as np
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import RESULTS, print_table, save  # noqa: E402

VERSION = "v1.0-trainval"
LOCATION = "boston-seaport"
NS = (1, 5, 10, 20)
# One schedule per model, sized from benchmarks/train_step.py and the cost of a validation pass (the 1,626
# database frames and 360 validation queries described anew), so that 3 seeds of every model fit the machine
# and each curve levels off: OT's steps are cheap, the fusion models' cost more. The last epoch or two run at
# half the learning rate (x0.5 every 2 epochs).
SCHEDULES = {
    "ot": dict(preset="tiny", epochs=4, steps_per_epoch=400, lr=1e-4, lr_step=2),
    "lcpr": dict(preset="cpu", epochs=3, steps_per_epoch=200, lr=1e-4, lr_step=2),
    "einet": dict(preset="cpu", epochs=3, steps_per_epoch=160, lr=1e-4, lr_step=2),
    "einet_rl": dict(preset="cpu", epochs=3, steps_per_epoch=160, lr=1e-4, lr_step=2),
    "einet_rc": dict(preset="cpu", epochs=3, steps_per_epoch=160, lr=1e-4, lr_step=2),
}
OT_STEPS = {k: SCHEDULES["ot"][k] for k in ("epochs", "steps_per_epoch")}
# Variants of a model for the design questions measured on this benchmark: (model, config overrides, schedule
# changes). The pseudo-depth image's treatment of camera points outside the LiDAR's field of view, the losses'
# reduction, the range-image columns each branch reads (264 as OT's tiny preset, not 132), and EINet's warm-up
# stage (400 single-frame steps in which the camera branch learns depth from the LiDAR first) (docs/learning.md).
VARIANTS = {
    "einet_264": ("einet", {"column_pool": 4}, {}),
    "einet_clamp": ("einet", {"pseudo_outside": "clamp"}, {}),
    "einet_wide": ("einet", {"pseudo_fov_deg": (25.0, -30.0)}, {}),
    "einet_sum": ("einet", {"depth_reduction": "sum", "reprojection_reduction": "sum"}, {}),
    "einet_warmup": ("einet", {}, {"warmup_steps": 400}),
    # The CPU preset before its images went down to 64 x 32, with its schedule then (320 steps).
    "einet_96x64": ("einet", {"image_height": 64, "image_width": 96, "cvt_grid": (2, 3)}, {"epochs": 2}),
    # The fusion models on OT's schedule (1,600 steps): how they rank, and the ablations' order, when each gets
    # as many tuples as OT (`--models ot,lcpr_long,einet_long,einet_rl_long,einet_rc_long --tag steps`).
    **{f"{m}_long": (m, {}, OT_STEPS) for m in ("lcpr", "einet", "einet_rl", "einet_rc")},
    # EINet's learning rate from 3e-5 to 1e-3 around the recipe's 1e-4 (`--tag lr`), and the warm-up
    # stage on OT's schedule, where the camera branch's real depth has 1,600 steps to be used (`--tag warmup-long`).
    **{f"einet_lr{lr}": ("einet", {}, {"lr": float(lr)}) for lr in ("3e-5", "5e-5", "3e-4", "1e-3")},
    "einet_long_warmup": ("einet", {}, {**OT_STEPS, "warmup_steps": 400}),
    # Twice OT's schedule (3,200 steps, x0.5 every 2 epochs): where each curve levels off (`--tag xlong`).
    **{f"{m}_xlong": (m, {}, {**OT_STEPS, "epochs": 2 * OT_STEPS["epochs"]}) for m in ("ot", "lcpr", "einet")},
}
# A row whose schedule starts as another's continues from that row's last checkpoint instead of training the
# shared epochs again: the epochs' tuple orders and the checkpoints' RNG states make it the same training.
CONTINUES = {"ot_xlong": "ot", **{f"{m}_xlong": f"{m}_long" for m in ("lcpr", "einet")}}
FLOOR = ("scan_context_lidar", "colour_layout_camera", "handcrafted_fusion")
CACHE_SIZE = (32, 64)  # (height, width): EINet's CPU preset's working resolution (the others resize at load)


def cache_dir(work: Path, size: tuple[int, int] = CACHE_SIZE) -> Path:
    """The cache folder for one working resolution (height, width)."""
    from einet.preprocess.cache import CacheConfig
    from einet.spec import ImageSize

    return work / CacheConfig(ImageSize(size[1], size[0])).folder_name()


def cache_size_of(name: str) -> tuple[int, int]:
    """The working resolution a row's cache must have: a variant's own image size, else the benchmark's."""
    overrides = model_of(name)[1]
    return overrides.get("image_height", CACHE_SIZE[0]), overrides.get("image_width", CACHE_SIZE[1])


def layout(work: Path, size: tuple[int, int] = CACHE_SIZE) -> tuple[Path, Path, Path]:
    """The world, split and cache folders inside --work."""
    return work / "world", work / "split", cache_dir(work, size)


def prepare(work: Path, workers: int, sizes: set[tuple[int, int]] = frozenset({CACHE_SIZE})) -> None:
    from einet.benchmark import SplitConfig, build
    from einet.preprocess.cache import CacheConfig
    from einet.preprocess.run import preprocess
    from einet.spec import ImageSize
    from einet.synth import generate

    world, split, _ = layout(work)
    generate(world, "medium", seed=0, workers=workers, progress=True)
    if not (split / "manifest.json").is_file():
        build(world, VERSION, SplitConfig(protocol="strict", locations=(LOCATION,)), split)
    for size in sorted(sizes):
        cfg = CacheConfig(ImageSize(size[1], size[0]))
        preprocess(world, VERSION, split, cache_dir(work, size), cfg, workers=workers, progress=True)


def model_of(name: str) -> tuple[str, dict]:
    """A benchmark row's model and its config overrides."""
    model, overrides, _ = VARIANTS.get(name, (name, {}, {}))
    return model, overrides


def schedule_of(name: str) -> dict:
    """A benchmark row's schedule: its model's, with a variant's changes."""
    model, _, changes = VARIANTS.get(name, (name, {}, {}))
    return {**SCHEDULES[model], **changes}


def continue_from(base: Path, run: Path) -> None:
    """Start `run` as a copy of the finished run `base`: its checkpoints, run.json and log, whose last row (that
    epoch is validated by final_scores, not in the loop) gets base's validation AR@N from base/eval-val."""
    import msgspec

    if not (base / "eval-val" / "results.json").is_file():
        raise SystemExit(f"{run} continues {base}: train and score that run first (--models {base.parent.name})")
    tmp = run.with_name(run.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    shutil.copytree(base / "checkpoints", tmp / "checkpoints")
    shutil.copyfile(base / "run.json", tmp / "run.json")
    rows = read_log(base)
    val = msgspec.json.decode((base / "eval-val" / "results.json").read_bytes())
    rows[-1].update({f"val_ar@{n}": recall(val, n) for n in NS})
    with open(tmp / "log.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    tmp.rename(run)


def train_run(world: Path, split: Path, cache: Path, run: Path, name: str, seed: int, progress: bool = True) -> None:
    """Train (or finish) one run. Every epoch but the last is validated in the loop; the last epoch's
    validation comes from `final_scores`, which describes the database once for validation and test queries."""
    from einet.train.checkpoint import latest_epoch
    from einet.train.config import TrainConfig
    from einet.train.loop import train

    model, overrides = model_of(name)
    # One recipe (Adam, x0.5 decays, the split's negatives) for every model: only the model changes.
    cfg = TrainConfig(model=model, seed=seed, validate=True, recipe="paper-common", **schedule_of(name))
    if latest_epoch(run) is None and run.exists():
        shutil.rmtree(run)  # died before its first checkpoint
    if name in CONTINUES and not run.exists():
        continue_from(run.parent.parent / CONTINUES[name] / run.name, run)
    for epochs, validate in ((cfg.epochs - 1, True), (cfg.epochs, False)):
        done = latest_epoch(run) or 0
        if epochs > done:
            train(world, VERSION, split, cache, run, replace(cfg, epochs=epochs, validate=validate),
                  resume=done > 0, progress=progress, **overrides)


def read_log(run: Path) -> list[dict]:
    with open(run / "log.csv", newline="") as f:
        return list(csv.DictReader(f))


def val_and_test(folder, evaluate) -> dict:
    """{"test": result, "val": result}, read from folder(set)/results.json where found, else made by
    evaluate(set, out, known). Validation reuses the test pass's database descriptors: one database pass."""
    import msgspec

    from einet.benchmark.evaluate import load_descriptors

    scores = {}
    for query_set in ("test", "val"):
        out = folder(query_set)
        if (out / "results.json").is_file():
            scores[query_set] = msgspec.json.decode((out / "results.json").read_bytes())
            continue
        known = load_descriptors(folder("test") / "descriptors.npz") if query_set == "val" else None
        scores[query_set] = evaluate(query_set, out, known)
    return scores


def final_scores(world: Path, split: Path, run: Path) -> dict:
    """Validation and test results of the run's last checkpoint (kept in RUN/eval-{val,test})."""
    from einet.evaluate.run import evaluate_run

    return val_and_test(lambda query_set: run / f"eval-{query_set}",
                        lambda query_set, out, known: evaluate_run(run, split, world, VERSION, query_set, out=out,
                                                                   ns=NS, figure=False, known=known))


def one_run(work: Path, name: str, seed: int, progress: bool = True) -> dict:
    """Train and score one (model, seed): its curve, its test result, its minutes."""
    started = time.perf_counter()
    world, split, cache = layout(work, cache_size_of(name))
    run = work / "runs" / name / f"seed{seed}"
    train_run(world, split, cache, run, name, seed, progress)
    scores = final_scores(world, split, run)
    log = read_log(run)
    steps = schedule_of(name)["steps_per_epoch"]
    return {"model": name, "seed": seed, "steps": [int(r["epoch"]) * steps for r in log],
            "val_ar1": [float(r["val_ar@1"]) for r in log[:-1]] + [recall(scores["val"], 1)], "test": scores["test"],
            "train_minutes": sum(float(r["seconds"]) for r in log) / 60,
            "minutes_this_invocation": (time.perf_counter() - started) / 60}


def one_thread() -> None:
    import torch

    torch.set_num_threads(1)


def floor_scores(work: Path, name: str) -> dict:
    """Validation and test results of a training-free descriptor (kept in WORK/floor/NAME-{val,test})."""
    from einet.data import CachedFrames
    from einet.evaluate.run import evaluate_model
    from einet.models import create_model
    from einet.nuscenes import NuScenesReader

    world, split, cache = layout(work)
    loader = CachedFrames(NuScenesReader(world, VERSION), cache)
    return val_and_test(lambda query_set: work / "floor" / f"{name}-{query_set}",
                        lambda query_set, out, known: evaluate_model(create_model(name), name, loader,
                                                                     split, out, query_set, NS,
                                                                     figure=False, known=known))


def recall(result: dict, n: int) -> float:
    return float(result["locations"][LOCATION]["recall_at"][str(n)])  # already a percentage


def curve_figure(curves: dict, floor_val: dict, out: Path) -> None:
    from einet.io.figures import pyplot, save_figure

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(9.5, 4.5))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for colour, (model, runs) in zip(colours, curves.items()):
        steps = np.array(runs[0]["steps"])
        values = np.array([r["val_ar1"] for r in runs])
        label = f"{model} (mean of {len(runs)} seeds)" if len(runs) > 1 else f"{model} (seed {runs[0]['seed']})"
        ax.plot(steps, values.mean(0), color=colour, marker="o", label=label)
        ax.fill_between(steps, values.min(0), values.max(0), color=colour, alpha=0.2)
    for style, (name, value) in zip(("--", ":", "-."), floor_val.items()):
        ax.axhline(value, color="grey", linestyle=style, label=f"{name} (training-free)")
    ax.set_xlabel("training steps (tuples of 1 query + 2 positives + 4 negatives)")
    ax.set_ylabel("validation AR@1 (%)")
    ax.set_title(f"Learning curves: medium world, {LOCATION}, strict protocol\n(band: min-max over seeds)", fontsize=10)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))  # beside the axes: no curve hidden
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, out, dpi=100)


def compared_rows(table: list[dict]) -> dict[str, dict]:
    """The row the targets compare for each model: its longest schedule in the table (`_xlong`, twice OT's
    steps; `_long`, OT's; else its own), so that a steps comparison compares every model on the same steps."""
    rows = {e["model"]: e for e in table}
    picked = {m: next((rows[r] for r in (f"{m}_xlong", f"{m}_long", m) if r in rows), None) for m in SCHEDULES}
    return {m: e for m, e in picked.items() if e is not None}


def check_targets(table: list[dict], fusion: float) -> tuple[dict, dict]:
    """The issue's targets on the table's test AR@1 (seed spread = max - min); "not measured" where a model
    they compare is not in the table."""
    spread = {e["model"]: float(np.max(e["ar@1"]) - np.min(e["ar@1"])) for e in table}
    rows = compared_rows(table)
    mean1 = {m: float(np.mean(e["ar@1"])) for m, e in rows.items()}
    targets = {
        # One seed has no spread to judge: "not measured", not a pass.
        "seed spread of AR@1 <= 3 points": {e["model"]: spread[e["model"]] <= 3 if len(e["ar@1"]) > 1
                                            else "not measured (one seed)" for e in table},
        "EINet above LCPR and OT": (mean1["einet"] > max(mean1["lcpr"], mean1["ot"])
                                    if {"einet", "lcpr", "ot"} <= set(mean1) else "not measured"),
        "ablation order (EINet > EINet-rC > EINet-rL)": " > ".join(rows[m]["model"] for m in sorted(
            (m for m in ("einet", "einet_rc", "einet_rl") if m in mean1), key=lambda m: -mean1[m])),
        "EINet at or above the training-free fusion": mean1["einet"] >= fusion if "einet" in mean1 else "not measured",
    }
    return spread, targets


def run_all(work: Path, runs: list[tuple[str, int]], jobs: int) -> tuple[dict, dict]:
    """Every (model, seed) run and the training-free floor, `jobs` at a time, each in its own process with
    one torch thread: the small CPU presets gain little from a second thread (benchmarks/train_step.py), so
    runs side by side finish sooner, and a run's numbers do not depend on the machine's core count."""
    # The fusion models' CPU-preset runs take longest: start them first so the cheap ones fill the gaps.
    runs = sorted(runs, key=lambda r: schedule_of(r[0])["preset"] != "cpu")
    done, floor = {}, {}
    with ProcessPoolExecutor(jobs, mp_context=get_context("spawn"), initializer=one_thread) as pool:
        futures = {pool.submit(one_run, work, model, seed, jobs == 1): (model, seed) for model, seed in runs}
        futures.update({pool.submit(floor_scores, work, name): name for name in FLOOR})
        for future in tqdm(as_completed(futures), total=len(futures), desc="learning benchmark", disable=jobs == 1):
            key, result = futures[future], future.result()
            if isinstance(key, str):
                floor[key] = result
            else:
                done[key] = result
                tqdm.write(f"{key[0]} seed {key[1]}: test AR@1 {recall(result['test'], 1):.1f}, "
                           f"{result['minutes_this_invocation']:.1f} min")
    return done, floor


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--work", type=Path, default=Path("data/learning"), help="world, split, cache and runs")
    parser.add_argument("--seeds", default="0,1,2", help="comma-separated seeds")
    parser.add_argument("--models", default=",".join(SCHEDULES),
                        help=f"comma-separated models or variants ({', '.join(VARIANTS)})")
    parser.add_argument("--workers", type=int, default=2, help="processes for the world and the cache")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                        help="runs trained at once, one torch thread each (default: one per core)")
    parser.add_argument("--tag", default="", help="write learning-TAG.{json,md,png} (a comparison of variants) "
                                                  "instead of the main results and docs/learning.png")
    args = parser.parse_args(argv)
    started = time.perf_counter()
    seeds = [int(s) for s in args.seeds.split(",")]
    models = args.models.split(",")
    unknown = [m for m in models if model_of(m)[0] not in SCHEDULES]
    if unknown:
        parser.error(f"unknown model or variant {unknown}; choose among {', '.join([*SCHEDULES, *VARIANTS])}")
    prepare(args.work, args.workers, {CACHE_SIZE, *map(cache_size_of, models)})  # the floor reads CACHE_SIZE
    prepared = time.perf_counter() - started
    runs = [(model, seed) for model in models for seed in seeds]
    done, floor = run_all(args.work, runs, args.jobs)
    curves = {model: [{k: done[model, s][k] for k in ("seed", "steps", "val_ar1")} for s in seeds]
              for model in models}
    tests = {key: r["test"] for key, r in done.items()}
    minutes = {key: r["train_minutes"] for key, r in done.items()}

    rows, table = [], []
    for model in models:
        ar = {n: np.array([recall(tests[model, s], n) for s in seeds]) for n in NS}
        sched = schedule_of(model)
        warmup = sched.get("warmup_steps", 0)
        entry = {"model": model, "overrides": model_of(model)[1], "preset": sched["preset"],
                 "steps": sched["epochs"] * sched["steps_per_epoch"], "warmup_steps": warmup,
                 "train_minutes": float(np.mean([minutes[model, s] for s in seeds])),
                 "run_minutes_this_invocation": [done[model, s]["minutes_this_invocation"] for s in seeds],
                 **{f"ar@{n}": [float(v) for v in ar[n]] for n in NS}}
        table.append(entry)
        rows.append([model, sched["preset"], f"{warmup} + {entry['steps']}" if warmup else entry["steps"],
                     f"{entry['train_minutes']:.1f}",
                     *[f"{ar[n].mean():.1f} ± {ar[n].std(ddof=1):.1f}" if len(seeds) > 1 else f"{ar[n][0]:.1f}"
                       for n in NS]])
    for name in FLOOR:
        rows.append([f"{name} (training-free)", "", "", "", *[f"{recall(floor[name]['test'], n):.1f}" for n in NS]])
    header = ["method", "preset", "steps (warm-up + tuples)", "train min", *[f"AR@{n}" for n in NS]]
    queries = floor[FLOOR[0]]["test"]["locations"][LOCATION]
    over = "mean ± std over seeds" if len(seeds) > 1 else "seed"
    title = (f"Learning benchmark: test AR@N (%), {over} {seeds}; {queries['queries']} test queries "
             f"of {LOCATION} ({queries['queries_without_ground_truth']} without a database frame within 9 m)")
    print_table(title, header, rows)

    spread, targets = check_targets(table, recall(floor["handcrafted_fusion"]["test"], 1))
    for name, value in targets.items():
        print(f"- {name}: {value}")
    floor_val = {name: recall(floor[name]["val"], 1) for name in FLOOR}
    RESULTS.mkdir(exist_ok=True)
    name = f"learning-{args.tag}" if args.tag else "learning"
    curve_figure(curves, floor_val, RESULTS / f"{name}.png")
    docs = Path(__file__).resolve().parents[1] / "docs" / f"{name}.png"
    shutil.copyfile(RESULTS / f"{name}.png", docs)
    markdown = "| " + " | ".join(header) + " |\n|" + "---|" * len(header) + "\n"
    markdown += "".join("| " + " | ".join(map(str, r)) + " |\n" for r in rows)
    (RESULTS / f"{name}.md").write_text(f"{title}\n\n{markdown}")
    payload = {"seeds": seeds, "schedules": {m: schedule_of(m) for m in models}, "table": table,
               "curves": curves,
               "floor": {f"{n}/{q}": {str(k): recall(r, k) for k in NS} for n, sets in floor.items()
                         for q, r in sets.items()},
               "spread_ar1": spread, "targets": {k: v for k, v in targets.items()},
               # Runs and scores found in --work are reused: this invocation's minutes cover only what it did
               # (wall clock, `jobs` runs at a time); the training minutes (validation and evaluation excluded)
               # are summed from every run's log.
               "minutes_this_invocation": (time.perf_counter() - started) / 60, "minutes_preparing": prepared / 60,
               "train_minutes_sum": float(sum(minutes.values())), "jobs": args.jobs}
    print(f"\nwritten {save(name, payload)}, {RESULTS / f'{name}.png'}, {docs}")
    return payload


if __name__ == "__main__":
    main()
