"""Train and score one row of the learning study for one seed, reusing what the workspace already holds."""

from __future__ import annotations

import time

from ...benchmark.evaluate import load_descriptors
from ...benchmark.files import load_set
from ...errors import EINetError
from ...evaluate.run import Evaluation
from ...io import remove_locked
from ...models import create_model
from ...runs import Run
from ...train.config import TrainConfig
from ...train.trainer import train
from ..scores import model_scores, reusable, run_scores
from .config import CONTINUES, LOCATION, NS, VERSION, Row, row
from .workspace import LearningWorkspace


def recall(result: dict, n: int) -> float:
    """AR@n (a percentage) of a result of the study's split."""
    return float(result["locations"][LOCATION]["recall_at"][str(n)])


def condition_recall(result: dict, condition: str, n: int = 1, location: str = LOCATION) -> float | None:
    """AR@n of the result's queries of one condition (day, night, rain) at `location` (the study's by default);
    None where it has none (or the result was scored before conditions were)."""
    found = result["locations"][location].get("by_condition", {}).get(condition)
    return float(found["recall_at"][str(n)]) if found and found["queries"] else None


def continue_from(base: Run, dest, ws: LearningWorkspace) -> Run:
    """Start `dest` as a fork of the finished run `base`; the log's last row (that epoch is validated by
    `final_scores`, not in the loop) gets base's validation AR@N."""
    epoch = base.latest_epoch()
    val = None if epoch is None else reusable(base.eval_dir("val"), ws.split, ws.ns,
                                              {"epoch": epoch, "weights_sha256": base.weights_sha256(epoch)})
    if val is None:
        raise EINetError(f"{dest} continues {base.path}: train and score that run first "
                         f"(--models {base.path.parent.name})")
    return base.fork(dest, {f"val_ar@{n}": recall(val, n) for n in NS})  # the columns training logs


def train_row(ws: LearningWorkspace, r: Row, seed: int, progress: bool = True) -> Run:
    """Train (or finish) one run, in one call. Every epoch but the last is validated in the loop
    (`validate_last=False`); the last epoch's validation comes from `final_scores`, which describes the database
    once for validation and test queries."""
    run = Run(ws.run(r.name, seed))
    cfg = TrainConfig(model=r.model, seed=seed, validate=True, validate_last=False, recipe="paper-common",
                      **r.schedule)
    if ws.scheme != "supervised" and r.name in CONTINUES:
        raise EINetError(f"learning study: {r.name} continues another row, in the supervised scheme only")
    if run.latest_epoch() is None and run.path.exists():
        remove_locked(run.path, "einet study learning")  # died before its first checkpoint (refused while trained)
    if r.name in CONTINUES and not run.path.exists():
        run = continue_from(Run(ws.run(CONTINUES[r.name], seed)), run.path, ws)
    done = run.latest_epoch() or 0
    if cfg.epochs > done:
        train(ws.data(r.cache_size), run.path, cfg, resume=done > 0, progress=progress, overrides=r.overrides)
    return run


def final_scores(run: Run, ws: LearningWorkspace) -> dict:
    """{"test", "val"} results of the run's last checkpoint (RUN/eval-test, RUN/eval-val; the validation
    reuses the test pass's database descriptors, and its AR@N completes the log's last row); "test" alone where
    the split has no validation queries (the self-supervised scheme's)."""
    epoch, scores = run.latest_epoch(), {}
    for query_set in query_sets(ws):
        known = load_descriptors(run.eval_dir("test") / "descriptors.npz") if query_set == "val" else None
        ev = Evaluation(query_set, ns=ws.ns, figure=False)
        scores[query_set] = run_scores(run, epoch, (ws.world, VERSION, ws.split), ev, run.eval_dir(query_set), known)
    if "val" in scores and int(run.log()[-1]["epoch"]) == epoch:  # the last epoch's validation, into the log
        run.complete_last_row({f"val_ar@{n}": recall(scores["val"], n) for n in NS})
    return scores


def query_sets(ws: LearningWorkspace) -> tuple[str, ...]:
    """The query sets scored: test, and val where the split has validation queries."""
    return ("test", "val") if len(load_set(ws.split, LOCATION, "val")) else ("test",)


def floor_scores(ws: LearningWorkspace, name: str) -> dict:
    """{"test", "val"} results of a training-free descriptor (WORK/floor[-SCHEME]/NAME-<set>)."""
    source, scores = ws.data().frames(), {}
    for query_set in query_sets(ws):
        out = ws.floor / f"{name}-{query_set}"
        known = load_descriptors(ws.floor / f"{name}-test" / "descriptors.npz") if query_set == "val" else None
        scores[query_set] = model_scores(lambda: create_model(name), name, source, ws.split,
                                         Evaluation(query_set, ns=ws.ns, figure=False), out, known=known)
    return scores


def init_scores(ws: LearningWorkspace, name: str, seed: int) -> dict:
    """Test AR@N of a row's model at its initialisation (random weights, NetVLAD's clusters from training frames
    as `einet train` starts a run): how much the study's training adds."""
    r = row(name)
    result = model_scores(lambda: create_model(r.model, preset=r.schedule["preset"], **r.overrides),
                          f"{name} (untrained)", ws.data(r.cache_size).frames(), ws.split,
                          Evaluation("test", ns=NS, figure=False), ws.root / "init" / f"{name}-seed{seed}", seed=seed)
    return {"model": name, "seed": seed, **{f"ar@{n}": recall(result, n) for n in NS}}


def one_run(ws: LearningWorkspace, name: str, seed: int, progress: bool = True) -> dict:
    """Train and score one (row, seed) on the workspace's scheme: its curve, its test result, its minutes."""
    started = time.perf_counter()
    r = row(name)
    run = train_row(ws, r, seed, progress)
    scores = final_scores(run, ws)
    log = run.log()
    steps = r.schedule["steps_per_epoch"]
    return {"model": name, "seed": seed, "steps": [int(e["epoch"]) * steps for e in log],
            # The validation curve, from the log alone (none in a split without validation queries).
            "val_ar1": [float(e["val_ar@1"]) for e in log] if "val" in scores else [],
            "test": scores["test"],
            "train_minutes": sum(float(e["seconds"]) for e in log) / 60,
            "minutes_this_invocation": (time.perf_counter() - started) / 60}
