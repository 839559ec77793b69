"""Train (or find) the runs an experiment needs and score them, reusing whatever is already on disk.

    REPORT/runs/<scheme>/<model>/           an `einet train` run (resumed when it has fewer epochs)
    REPORT/runs/<scheme>/<model>/eval-<tag>   its scores on one split, query set and set of locations
    REPORT/scores/<tag>/<model>/              scores of training-free and untrained models
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

from ..data import CachedFrames
from ..evaluate.run import Evaluation
from ..io import remove_locked
from ..models import create_model, model_class
from ..nuscenes import NuScenesReader
from ..nuscenes.schema import LOCATION_ABBR
from ..runs import Run, RunData
from ..train.trainer import train
from . import scores
from .config import ExperimentConfig
from .workspace import Workspace


def trained_run(ws: Workspace, cfg: ExperimentConfig, model: str, scheme: str, split: Path,
                progress: bool = True) -> tuple[Path, int]:
    """The run folder and the epoch to score (a run with more epochs than asked is scored at that epoch)."""
    run = Run(ws.root / "runs" / scheme / model)
    tc = cfg.train_config(model).resolved()
    if scheme == "self-supervised" and tc.negatives == "mined":
        # Mining (LCPR's and NetVLAD's recipes) ranks database frames by their distance to the query, and
        # self-supervised training has no positions: such runs take the split's own negatives (said under Fig. 3).
        tc = replace(tc, negatives="fixed")
    data = RunData(ws.dataroot, ws.version, split, ws.cache)
    last = run.latest_epoch()
    if last is not None and not run.trained_on(split):
        # The workspace rebuilt this split (new data or a new split format): its old runs learnt other tuples.
        print(f"{run.path}: trained on an earlier version of {split.name}; training it again", file=sys.stderr)
        remove_locked(run.path, "einet experiments")
        last = None
    if last is not None:
        run.check_matches(tc.to_dict(), cfg.model_overrides(model))
        if last >= tc.epochs:
            return run.path, tc.epochs
    train(data, run.path, tc, resume=last is not None, progress=progress, overrides=cfg.model_overrides(model))
    return run.path, tc.epochs


def _tag(split: Path, query_set: str, locations) -> str:
    return "-".join([split.name, query_set, *(LOCATION_ABBR[loc] for loc in locations)])


def score_run(ws: Workspace, trained: tuple[Path, int], split: Path, ns, locations, query_set: str = "test") -> dict:
    """Scores of a run on the queries of `locations`."""
    run, epoch = Run(trained[0]), trained[1]
    ev = Evaluation(query_set, tuple(locations), tuple(ns), figure=False)
    out = run.eval_dir(_tag(split, query_set, locations))
    return scores.run_scores(run, epoch, (ws.dataroot, ws.version, split), ev, out)


def score_model(ws: Workspace, cfg: ExperimentConfig, model: str, split: Path, ns, locations,
                 untrained: bool = False, query_set: str = "test") -> dict:
    """A training-free model, or a learned one at its initialisation (as training would start it)."""
    name = f"{model} (untrained)" if untrained else model
    out = ws.root / "scores" / _tag(split, query_set, locations) / (f"{model}-untrained" if untrained else model)

    def make():
        if model_class(model).training_free():
            return create_model(model)
        return create_model(model, preset=cfg.preset_of(model), **cfg.model_overrides(model))

    loader = CachedFrames(NuScenesReader(ws.dataroot, ws.version), ws.cache)
    ev = Evaluation(query_set, tuple(locations), tuple(ns), figure=False)
    return scores.model_scores(make, name, loader, split, ev, out, seed=cfg.train.seed if untrained else None)
