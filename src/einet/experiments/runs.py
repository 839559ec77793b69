"""Train (or find) the runs an experiment needs and score them, reusing whatever is already on disk.

    REPORT/runs/<scheme>/<model>/           an `einet train` run (resumed when it has fewer epochs)
    REPORT/runs/<scheme>/<model>/eval-<tag>   its scores on one split, query set and set of locations
    REPORT/scores/<tag>/<model>/              scores of training-free and untrained models
"""

from __future__ import annotations

import shutil
import sys
from dataclasses import replace
from pathlib import Path

import msgspec
import torch

from ..data import CachedFrames
from ..errors import EINetError
from ..evaluate.run import evaluate_model, evaluate_run
from ..models import code_fingerprint, create_model, model_class
from ..nuscenes import NuScenesReader
from ..nuscenes.schema import LOCATION_ABBR
from ..train.checkpoint import latest_epoch
from ..train.config import TrainConfig
from ..train.loop import initialise, run_info, train, trained_on
from .config import ExperimentConfig
from .workspace import Workspace


def trained_run(ws: Workspace, cfg: ExperimentConfig, model: str, scheme: str, split: Path,
                progress: bool = True) -> tuple[Path, int]:
    """The run folder and the epoch to score (a run with more epochs than asked is scored at that epoch)."""
    run = ws.root / "runs" / scheme / model
    tc = cfg.train_config(model).resolved()
    if scheme == "self-supervised" and tc.negatives == "mined":
        # Mining (LCPR's and NetVLAD's recipes) ranks database frames by their distance to the query, and
        # self-supervised training has no positions: such runs take the split's own negatives (said under Fig. 3).
        tc = replace(tc, negatives="fixed")
    last = latest_epoch(run)
    if last is not None and not trained_on(run, split):
        # The workspace rebuilt this split (new data or a new split format): its old runs learnt other tuples.
        print(f"{run}: trained on an earlier version of {split.name}; training it again", file=sys.stderr)
        shutil.rmtree(run)
        last = None
    if last is not None:
        # The resolved settings are compared (not which recipe named them); settings added since the run was
        # made count as the paper's common recipe, which is how runs were trained before recipes.
        skip = ("epochs", "recipe")
        wanted = msgspec.json.decode(msgspec.json.encode(tc.to_dict()))
        defaults = TrainConfig(model=model, recipe="paper-common").resolved().to_dict()
        stored = {**msgspec.json.decode(msgspec.json.encode(defaults)), **run_info(run)["train"]}
        if {k: v for k, v in stored.items() if k not in skip} != {k: v for k, v in wanted.items() if k not in skip}:
            raise EINetError(f"{run} was trained with other settings ({stored}); delete it or use another --out")
        if run_info(run).get("overrides", {}) != msgspec.json.decode(msgspec.json.encode(cfg.model_overrides(model))):
            raise EINetError(f"{run} was trained with model overrides {run_info(run).get('overrides')}, not "
                             f"{cfg.model_overrides(model)}; delete it or use another --out")
        if last >= tc.epochs:
            return run, tc.epochs
    train(ws.dataroot, ws.version, split, ws.cache, run, tc, resume=last is not None, progress=progress,
          **cfg.model_overrides(model))
    return run, tc.epochs


def _tag(split: Path, query_set: str, locations) -> str:
    return "-".join([split.name, query_set, *(LOCATION_ABBR[loc] for loc in locations)])


def run_scores(ws: Workspace, trained: tuple[Path, int], split: Path, ns, locations, query_set: str = "test") -> dict:
    """Scores of a run on the queries of `locations`."""
    run, epoch = trained
    out = run / f"eval-{_tag(split, query_set, locations)}"
    old = _reusable(out, split, ns)
    if old is not None and old.get("epoch") == epoch:
        return old
    return evaluate_run(run, split, ws.dataroot, ws.version, query_set, epoch, out=out, ns=ns, figure=False,
                        locations=locations)


def model_scores(ws: Workspace, cfg: ExperimentConfig, model: str, split: Path, ns, locations,
                 untrained: bool = False, query_set: str = "test") -> dict:
    """A training-free model, or a learned one at its initialisation (as training would start it).

    Reused from disk only when the models' code is the one that computed it (nothing is trained here, so a
    changed descriptor would otherwise keep its old scores).
    """
    name = f"{model} (untrained)" if untrained else model
    out = ws.root / "scores" / _tag(split, query_set, locations) / (f"{model}-untrained" if untrained else model)
    code = code_fingerprint()
    old = _reusable(out, split, ns)
    if old is not None and old.get("model_code") == code:
        return old
    torch.manual_seed(cfg.train.seed)
    net = (create_model(model) if model_class(model).training_free() else
           create_model(model, preset=cfg.preset_of(model), **cfg.model_overrides(model)))
    loader = CachedFrames(NuScenesReader(ws.dataroot, ws.version), ws.cache)
    if untrained:
        loader.check_model(net, model)
        initialise(net, loader, split, cfg.train.seed)
    return evaluate_model(net, name, loader, split, out, query_set, ns, figure=False, locations=locations,
                          info={"model_code": code})


def _reusable(out: Path, split: Path, ns) -> dict | None:
    """Scores already in OUT/results.json for this split and these N, else None."""
    found = out / "results.json"
    if not found.is_file():
        return None
    old = msgspec.json.decode(found.read_bytes())
    first = next(iter(old["locations"].values()), {})
    same_ns = list(first.get("recall_at", {})) == [str(n) for n in ns]
    return old if old.get("split") == str(split) and same_ns else None
