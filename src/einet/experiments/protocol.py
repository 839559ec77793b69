"""The supervised runs under the paper's protocol (`einet experiments --tables protocol`): the leak, measured.

The study trains and scores on the strict protocol, whose database holds only frames from before the date
threshold. Under the paper's protocol a test query's own drive is in the database too, so a query can be
matched to frames of its own drive a few seconds away: every descriptor scores higher, and a descriptor that
recognises a drive rather than a place gains most. Each run's last checkpoint is scored on the paper
protocol's split of the same world and location (WORK/split-paper, built on first use; its frames are added
to the run's cache), into RUN/eval-test-paper-protocol; the training-free floor into WORK/floor-paper.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..evaluate.run import Evaluation
from ..models import create_model
from ..nuscenes import CONDITIONS, NuScenesReader
from ..preprocess.cache import CacheConfig, load_cache_manifest
from ..preprocess.run import preprocess
from ..runs import RunData
from .budgets import FLOOR
from .rows import condition_recall, floor_scores, recall, scored_run
from .scores import model_scores, run_scores
from .variants import NS
from .workspace import Workspace, ensure_split


def paper_split(ws: Workspace, caches: list[Path], workers: int = -1, progress: bool = True) -> Path:
    """WORK/split-paper (the paper's protocol, the workspace's location), its frames added to each cache."""
    paper = ws.with_protocol("paper")
    reader = NuScenesReader(ws.dataroot, ws.version)
    ensure_split(reader, str(ws.dataroot), ws.version, paper.split_config(), paper.split)
    for cache in dict.fromkeys(caches):
        cfg = CacheConfig.from_manifest(load_cache_manifest(cache), cache)
        preprocess(ws.dataroot, ws.version, paper.split, cache, cfg, workers=workers, progress=progress)
    return paper.split


def protocol_scores(ws: Workspace, models: tuple[str, ...], seeds: tuple[int, ...], workers: int = -1,
                    progress: bool = True) -> dict:
    """{"runs": [{model, seed, strict, paper, paper_by_condition}], "floor": {name: {strict, paper,
    paper_by_condition}}, "summary": per model the mean strict and paper AR@1, their difference and the paper
    protocol's AR@1 by condition}."""
    runs = [(name, seed, *scored_run(ws, name, seed)) for name in models for seed in seeds]
    split = paper_split(ws, [run.trained_cache() for _, _, run, _, _ in runs] + [ws.cache()], workers, progress)
    ev = Evaluation("test", ns=NS, figure=False, workers=workers)
    rows = []
    for name, seed, run, epoch, clean in runs:
        paper = run_scores(run, epoch, RunData(ws.dataroot, ws.version, split, None), ev, "paper-protocol")
        rows.append({"model": name, "seed": seed, "strict": recall(clean, 1), "paper": recall(paper, 1),
                     "paper_by_condition": by_condition(paper)})
    source = RunData(ws.dataroot, ws.version, split, ws.cache()).frames()
    floor = {}
    for name in FLOOR:
        paper = model_scores(lambda name=name: create_model(name), name, source, split, ev,
                             ws.with_protocol("paper").floor / f"{name}-test")
        floor[name] = {"strict": recall(floor_scores(ws, name)["test"], 1), "paper": recall(paper, 1),
                       "paper_by_condition": by_condition(paper)}
    summary = {}
    for name in models:
        mine = [r for r in rows if r["model"] == name]
        strict, paper = (float(np.mean([r[k] for r in mine])) for k in ("strict", "paper"))
        conditions = {c: [r["paper_by_condition"][c] for r in mine if r["paper_by_condition"][c] is not None]
                      for c in CONDITIONS}
        summary[name] = {"strict": strict, "paper": paper, "leak": paper - strict,
                         "paper_by_condition": {c: float(np.mean(v)) if v else None for c, v in conditions.items()}}
    return {"seeds": list(seeds), "runs": rows, "floor": floor, "summary": summary}


def by_condition(result: dict) -> dict:
    """AR@1 of a result's day, night and rain queries (None where it has none)."""
    return {c: condition_recall(result, c) for c in CONDITIONS}


def markdown(payload: dict) -> str:
    lines = [f"Test AR@1 (%) of the study's runs (trained on the strict protocol), mean over seeds "
             f"{payload['seeds']}, scored on the strict protocol and on the paper's (a query's own drive in the "
             "database), and the paper protocol's AR@1 by condition", "",
             "| method | strict | paper protocol | leak | paper: day / night / rain |", "|---|---|---|---|---|"]
    lines += [f"| {m} | {s['strict']:.1f} | {s['paper']:.1f} | {s['leak']:+.1f} | {_conditions(s)} |"
              for m, s in payload["summary"].items()]
    lines += [f"| {m} (training-free) | {s['strict']:.1f} | {s['paper']:.1f} | {s['paper'] - s['strict']:+.1f} | "
              f"{_conditions(s)} |" for m, s in payload["floor"].items()]
    return "\n".join(lines) + "\n"


def _conditions(cells: dict) -> str:
    found = cells.get("paper_by_condition", {})
    return " / ".join("-" if found.get(c) is None else f"{found[c]:.1f}" for c in CONDITIONS)
