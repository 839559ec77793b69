"""`einet experiments`: the paper's experiments on any dataroot, as one report folder.

Table I (every method, supervised, trained and tested on the training location), Fig. 3 (the fusion
methods trained self-supervised: AR@x curve), Table II (EINet and its ablations), Table III (trained on the
training location, tested on the others), Table IV (EINet's runtime per module). Each table is written as
Markdown and CSV and states its protocol and settings; REPORT/report.md holds them all.
"""

from __future__ import annotations

import platform
import time
from pathlib import Path

import torch

from ..benchmark.metrics import DEFAULT_NS as NS  # the paper's AR@1/5/10/20: one definition
from ..io import write_bytes, write_json
from ..models import check_preset, create_model, model_class, random_init
from ..models.summary import example_batch
from ..nuscenes.schema import LOCATION_ABBR
from ..report.runtime import PAPER_MS, module_times
from ..runs import to_device
from .config import ExperimentConfig
from .runs import score_model, score_run, trained_run
from .tables import cell, curve_figure, recall, write_table
from .workspace import Workspace, prepare


def _setting(cfg: ExperimentConfig, scheme: str) -> str:
    t = cfg.train
    given = ", ".join(f"{k} {getattr(t, k):g}" if isinstance(getattr(t, k), float) else f"{k} {getattr(t, k)}"
                      for k in ("epochs", "optimizer", "lr", "lr_step", "lr_gamma", "negatives")
                      if getattr(t, k) is not None)
    recipe = "each model's own recipe" if t.recipe == "model" else "the paper's recipe for every model"
    budget = (recipe + (f", {given}" if given else "")
              + (f", {t.steps_per_epoch} steps an epoch" if t.steps_per_epoch else ""))
    extra = "; per-model budgets " + ", ".join(f"{m}: {b}" for m, b in cfg.budgets.items()) if cfg.budgets else ""
    init = {None: f"each preset's ({'ImageNet' if cfg.preset == 'paper' else 'random'} image encoders)",
            "imagenet": "ImageNet image encoders", "none": "random"}.get(cfg.pretrained, f"from {cfg.pretrained}")
    sets = "; config " + ", ".join(f"{k}={v}" for k, v in cfg.overrides.items()) if cfg.overrides else ""
    return (f"NUSC-PR {scheme}, {cfg.protocol} protocol, trained on {cfg.train_location}; {cfg.preset_note()}; "
            f"initialisation {init}; {budget}{extra}{sets}; seed {t.seed}")


def _recall_rows(results: dict[str, dict], location: str, ns=NS) -> list[list[str]]:
    return [[name, model_class(name.split(" ")[0]).modality] + [cell(recall(r, location, n)) for n in ns]
            for name, r in results.items()]


def table1(ws: Workspace, cfg: ExperimentConfig, progress: bool) -> tuple[str, dict]:
    loc = cfg.train_location
    results = {}
    for model in cfg.table1:
        trained = trained_run(ws, cfg, model, "supervised", ws.supervised, progress)
        results[model] = score_run(ws, trained, ws.supervised, NS, [loc])
    for model in cfg.untrained:
        results[f"{model} (untrained)"] = score_model(ws, cfg, model, ws.supervised, NS, [loc], True)
    floor = {m: score_model(ws, cfg, m, ws.supervised, NS, [loc]) for m in cfg.floor_models()}
    rows = _recall_rows(results, loc)
    if floor:
        rows += [["*training-free floor*", "", "", "", "", ""]] + _recall_rows(floor, loc)
    queries = next(iter({**results, **floor}.values()))["locations"][loc]
    notes = [_setting(cfg, "supervised"),
             f"{queries['queries']} test queries ({queries.get('queries_without_ground_truth', 0)} without ground "
             f"truth, counted as failures), database {queries['database']}"]
    md = write_table(ws.root, "table1", f"Table I: supervised place recognition on {loc} (AR@N, %)",
                     ["Method", "Modality"] + [f"AR@{n}" for n in NS], rows, notes)
    return md, {**results, **floor}


def figure3(ws: Workspace, cfg: ExperimentConfig, progress: bool) -> tuple[str, dict]:
    ns = tuple(range(1, cfg.curve_max_n + 1))
    loc = cfg.train_location
    curves, results = {}, {}
    for model in cfg.fig3:
        trained = trained_run(ws, cfg, model, "self-supervised", ws.self_supervised, progress)
        results[model] = score_run(ws, trained, ws.self_supervised, ns, [loc])
        curves[model] = [recall(results[model], loc, n) for n in ns]
    title = f"Fig. 3: self-supervised, {loc}, {cfg.protocol} protocol, {cfg.preset_note()}"
    curve_figure(curves, title, ws.root / "fig3.png")
    rows = [[m] + [cell(v) for v in c] for m, c in curves.items()]
    md = write_table(ws.root, "fig3", "Fig. 3: AR@x of the fusion methods, self-supervised (%)",
                     ["Method"] + [f"AR@{n}" for n in ns], rows, [_setting(cfg, "self-supervised"),
                                                                  "recipes that mine negatives by position "
                                                                  "(LCPR's) take the split's own negatives here: "
                                                                  "self-supervised training has no positions",
                                                                  "curve: fig3.png"])
    return md + "\n![Fig. 3](fig3.png)\n", results


def table2(ws: Workspace, cfg: ExperimentConfig, progress: bool) -> tuple[str, dict]:
    results = {}
    for model in cfg.table2:
        trained = trained_run(ws, cfg, model, "supervised", ws.supervised, progress)
        results[model] = score_run(ws, trained, ws.supervised, NS, [cfg.train_location])
    notes = [_setting(cfg, "supervised"), "einet_rl: no depth supervision (lambda_d = 0); einet_rc: no "
             "appearance rendering (the LiDAR branch reads the range only)"]
    md = write_table(ws.root, "table2", f"Table II: ablation on {cfg.train_location} (AR@N, %)",
                     ["Method", "Modality"] + [f"AR@{n}" for n in NS], _recall_rows(results, cfg.train_location),
                     notes)
    return md, results


def table3(ws: Workspace, cfg: ExperimentConfig, progress: bool) -> tuple[str, dict]:
    others = [loc for loc in ws.locations if loc != cfg.train_location]
    results = {}
    for model in cfg.table3 if others else ():
        trained = trained_run(ws, cfg, model, "supervised", ws.supervised, progress)
        results[model] = score_run(ws, trained, ws.supervised, NS, others)
    header = ["Method"] + [f"{LOCATION_ABBR[loc].upper()} AR@{n}" for loc in others for n in (1, 5)]
    rows = [[m] + [cell(recall(r, loc, n)) for loc in others for n in (1, 5)] for m, r in results.items()]
    notes = [_setting(cfg, "supervised") + "; tested on each other location's test queries against its own "
             "database, without retraining"]
    if not others:
        notes.append(f"this dataroot has no location besides {cfg.train_location}: nothing to generalise to")
    md = write_table(ws.root, "table3", f"Table III: trained on {cfg.train_location}, tested elsewhere (%)",
                     header, rows, notes)
    return md, results


def table4(ws: Workspace, cfg: ExperimentConfig) -> tuple[str, dict]:
    device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    preset = cfg.preset_of("einet")
    model = create_model("einet", preset=preset, **random_init("einet")).eval().to(device)  # timing only
    times = module_times(model, to_device(example_batch(model), device), repeat=3)
    rows = [[name, f"{ms:.1f}", f"{PAPER_MS[name]:.2f}"] for name, ms in times.items()]
    where = torch.cuda.get_device_name(device) if device.type == "cuda" else (platform.processor() or "CPU")
    notes = [f"preset {preset}, batch 1, fp32, median of 3 runs after a warm-up, {where}, "
             f"{torch.get_num_threads()} torch threads", "paper: one NVIDIA A100"]
    md = write_table(ws.root, "table4", "Table IV: EINet runtime per module (ms per frame)",
                     ["Module", f"ours ({device.type})", "paper (A100)"], rows, notes)
    return md, times


def run_experiments(dataroot: str | Path, version: str, out: str | Path, cfg: ExperimentConfig,
                    progress: bool = True) -> dict:
    started = time.perf_counter()
    cfg.check_overrides()
    for model in cfg.trained_models():  # before any split or cache is written
        check_preset(model, cfg.preset_of(model))
        if model_class(model).pretrainable:  # its ImageNet weights (or file) must be there: build it once
            create_model(model, preset=cfg.preset_of(model), **cfg.model_overrides(model))
    ws = prepare(dataroot, version, out, cfg, progress)
    sections, results = [], {}
    steps = {"I": lambda: table1(ws, cfg, progress), "fig3": lambda: figure3(ws, cfg, progress),
             "II": lambda: table2(ws, cfg, progress), "III": lambda: table3(ws, cfg, progress),
             "IV": lambda: table4(ws, cfg)}
    for name in cfg.tables:
        md, results[name] = steps[name]()
        sections.append(md)
    header = (f"# EINet experiments\n\nDataroot {ws.dataroot} ({version}), locations {', '.join(ws.locations)}; "
              f"{time.perf_counter() - started:.0f} s.\n\n")
    write_bytes(ws.root / "report.md", (header + "\n".join(sections)).encode())
    write_json(ws.root / "report.json", {"config": cfg.to_dict(), "dataroot": ws.dataroot, "version": version,
                                         "results": results})
    return {"root": str(ws.root), "markdown": "\n".join(sections), "results": results}
