"""Train and score one row of a table for one seed, reusing what the workspace already holds."""

from __future__ import annotations

import time
from dataclasses import replace

from ..benchmark.evaluate import load_descriptors
from ..benchmark.files import load_set
from ..errors import EINetError
from ..evaluate.run import Evaluation
from ..io import remove_locked
from ..models import create_model
from ..runs import Run
from ..train.config import TrainConfig
from ..train.trainer import train
from .scores import model_scores, run_scores, stored_descriptors, stored_run_scores
from .variants import CONTINUES, NS, Row
from .workspace import LOCATION, Workspace


def recall(result: dict, n: int, location: str = LOCATION) -> float:
    """AR@n (a percentage) of a result at `location` (the training location by default)."""
    return float(result["locations"][location]["recall_at"][str(n)])


def condition_recall(result: dict, condition: str, n: int = 1, location: str = LOCATION) -> float | None:
    """AR@n of the result's queries of one condition (day, night, rain) at `location` (the training one by
    default); None where it has none (or the result was scored before conditions were)."""
    found = result["locations"][location].get("by_condition", {}).get(condition)
    return float(found["recall_at"][str(n)]) if found and found["queries"] else None


def continue_from(base: Run, dest, ws: Workspace) -> Run:
    """Start `dest` as a fork of the finished run `base`; the log's last row (that epoch is validated by
    `final_scores`, not in the loop) gets base's validation AR@N."""
    epoch = base.latest_epoch()
    val = None if epoch is None else stored_run_scores(base, epoch, ws.split, Evaluation("val", ns=ws.ns))
    if val is None:
        raise EINetError(f"{dest} continues {base.path}: train and score that run first "
                         f"(--models {base.path.parent.name})")
    return base.fork(dest, {f"val_ar@{n}": recall(val, n, ws.location) for n in NS})  # the columns training logs


def train_config(ws: Workspace, r: Row, seed: int) -> TrainConfig:
    """The row's training settings. Every epoch but the last is validated in the loop (`validate_last=False`):
    the last epoch's validation comes from `final_scores`, which describes the database once for validation and
    test queries. Self-supervised training has no positions, so a recipe that mines negatives by position
    (LCPR's, NetVLAD's) takes the split's own there."""
    cfg = TrainConfig(model=r.model, seed=seed, validate_last=False, **r.schedule)
    if ws.scheme == "self-supervised" and cfg.resolved().negatives == "mined":
        cfg = replace(cfg, negatives="fixed")
    return cfg


def train_row(ws: Workspace, r: Row, seed: int, progress: bool = True) -> Run:
    """Train (or finish) one run, in one call."""
    run = Run(ws.run(r.name, seed))
    cfg = train_config(ws, r, seed)
    if ws.scheme != "supervised" and r.name in CONTINUES:
        raise EINetError(f"experiments: {r.name} continues another row, in the supervised scheme only")
    if run.latest_epoch() is None and run.path.exists():
        remove_locked(run.path, "einet experiments")  # died before its first checkpoint (refused while trained)
    if r.name in CONTINUES and not run.path.exists():
        run = continue_from(Run(ws.run(CONTINUES[r.name], seed)), run.path, ws)
    done = run.latest_epoch() or 0
    if done and not run.trained_on(ws.split):
        # The workspace rebuilt this split (new data or a new split format): the run learnt other tuples.
        remove_locked(run.path, "einet experiments")
        done = 0
    if done:  # a finished run too: its scores stand for this row only while it was trained as the row says
        run.check_matches(cfg.resolved().to_dict(), r.overrides, TrainConfig().to_dict())
    if cfg.resolved().epochs > done:
        train(ws.data(r.cache_size), run.path, cfg, resume=done > 0, progress=progress, overrides=r.overrides)
    return run


def final_scores(run: Run, ws: Workspace, validated: bool = True) -> dict:
    """{"test", "val"} results of the run's last checkpoint (RUN/eval-test, RUN/eval-val; the validation
    reuses the test pass's database descriptors, and its AR@N completes the log's last row); "test" alone where
    the split has no validation queries (the self-supervised scheme's) or the row is not `validated`."""
    epoch, scores = run.latest_epoch(), {}
    for query_set in query_sets(ws) if validated else ("test",):
        ev = Evaluation(query_set, ns=ws.ns, figure=False)
        known = stored_descriptors(run, Evaluation("test", ns=ws.ns)) if query_set == "val" else None
        scores[query_set] = run_scores(run, epoch, ws.run_data(), ev, known=known)
    if "val" in scores and int(run.log()[-1]["epoch"]) == epoch:  # the last epoch's validation, into the log
        run.complete_last_row({f"val_ar@{n}": recall(scores["val"], n, ws.location) for n in NS})
    return scores


def query_sets(ws: Workspace) -> tuple[str, ...]:
    """The query sets scored: test, and val where the split has validation queries."""
    return ("test", "val") if len(load_set(ws.split, ws.location, "val")) else ("test",)


def floor_scores(ws: Workspace, name: str) -> dict:
    """{"test", "val"} results of a training-free descriptor (WORK/floor[-SCHEME]/NAME-<set>)."""
    source, scores = ws.data().frames(), {}
    for query_set in query_sets(ws):
        out = ws.floor / f"{name}-{query_set}"
        known = load_descriptors(ws.floor / f"{name}-test" / "descriptors.npz") if query_set == "val" else None
        scores[query_set] = model_scores(lambda: create_model(name), name, source, ws.split,
                                         Evaluation(query_set, ns=ws.ns, figure=False), out, known=known)
    return scores


def init_scores(ws: Workspace, r: Row, seed: int) -> dict:
    """Test scores of a row's model at its initialisation (random weights, NetVLAD's clusters from training
    frames as `einet train` starts a run): how much training adds (WORK/init/<row>-seed<s>)."""
    return model_scores(lambda: create_model(r.model, preset=r.schedule["preset"], **r.overrides),
                        f"{r.name} (untrained)", ws.data(r.cache_size).frames(), ws.split,
                        Evaluation("test", ns=ws.ns, figure=False), ws.root / "init" / f"{r.name}-seed{seed}",
                        seed=seed)


def scored_run(ws: Workspace, name: str, seed: int) -> tuple[Run, int, dict]:
    """(run, its last epoch, its clean test scores); EINetError naming the command when it is not there."""
    run = Run(ws.run(name, seed))
    epoch = run.latest_epoch() if run.path.is_dir() else None
    clean = None if epoch is None else stored_run_scores(run, epoch, ws.split, Evaluation("test", ns=ws.ns))
    if clean is None:
        raise EINetError(f"{run.path}: no scored checkpoint; run `einet study learning --work {ws.root} "
                         f"--models {name} --seeds {seed}` first")
    return run, epoch, clean


def one_run(ws: Workspace, r: Row, seed: int, progress: bool = True) -> dict:
    """Train and score one (row, seed) on the workspace's scheme: its curve, its test result, its minutes."""
    started = time.perf_counter()
    run = train_row(ws, r, seed, progress)
    validated = bool(r.schedule.get("validate", True))
    scores = final_scores(run, ws, validated)
    log = run.log()
    steps = r.schedule.get("steps_per_epoch", 0)
    return {"model": r.name, "seed": seed, "steps": [int(e["epoch"]) * steps for e in log] if steps else [],
            # The validation curve, from the log alone (none in a split without validation queries).
            "val_ar1": [float(e["val_ar@1"]) for e in log] if "val" in scores else [],
            "test": scores["test"],
            "train_minutes": sum(float(e["seconds"]) for e in log) / 60,
            "minutes_this_invocation": (time.perf_counter() - started) / 60}
