"""One table of rows x seeds (Tables I and II, Fig. 3, a variant comparison): every run and the training-free
floor side by side, then the report. `einet study learning` is one such table; `einet experiments` makes
several on the same workspace."""

from __future__ import annotations

import time
from pathlib import Path

from tqdm import tqdm

from ..machine import float_environment, usable_cores
from .config import TableConfig
from .pool import one_thread, run_in_pool
from .rows import floor_scores, init_scores, one_run, recall
from .table_report import summarise, write_report
from .variants import CONTINUES
from .workspace import Workspace, prepare


def _tasks(ws: Workspace, cfg: TableConfig, progress: bool, jobs: int) -> list[tuple]:
    """(fn, args, key) of every score the table needs. The training-free floor first: minutes, where the runs
    take an hour or more, and its scores (by condition too) describe the world before any model is trained.
    The fusion models' CPU-preset runs take longest: they start next so that the cheap ones fill the gaps; a
    row that continues another runs after it."""
    tasks = [(floor_scores, (ws, name), ("floor", name)) for name in cfg.budget.floor]
    tasks += [(init_scores, (ws, r, cfg.seeds[0]), ("untrained", r.name)) for r in cfg.rows if r.name in cfg.untrained]
    runs = sorted(((r, s) for r in cfg.rows for s in cfg.seeds),
                  key=lambda rs: (rs[0].name in CONTINUES, rs[0].schedule["preset"] != "cpu"))
    return tasks + [(one_run, (ws, r, seed, progress and jobs == 1), (r.name, seed)) for r, seed in runs]


def _run_all(ws: Workspace, cfg: TableConfig, jobs: int, progress: bool) -> dict:
    """{"runs": {(row, seed): one_run's result}, "floor": {model: floor_scores'}, "untrained": {row: result}};
    `jobs` processes at a time, each with one torch thread (the small CPU presets gain little from a second
    one, so runs side by side finish sooner, and a run's numbers do not depend on the machine's core count);
    jobs=1 runs here, in turn."""
    import torch

    found = {"runs": {}, "floor": {}, "untrained": {}}

    def keep(key, result) -> None:
        if key[0] in ("floor", "untrained"):
            found[key[0]][key[1]] = result
            return
        found["runs"][key] = result
        tqdm.write(f"{key[0]} seed {key[1]}: test AR@1 {recall(result['test'], 1, ws.location):.1f}, "
                   f"{result['minutes_this_invocation']:.1f} min")

    tasks = _tasks(ws, cfg, progress, jobs)
    if jobs == 1:
        threads = torch.get_num_threads()
        one_thread()
        try:
            for fn, args, key in tasks:
                keep(key, fn(*args))
        finally:
            torch.set_num_threads(threads)
        return found
    run_in_pool(tasks, jobs, keep, progress)
    return found


def run_table(ws: Workspace, out: str | Path, cfg: TableConfig, progress: bool = True) -> dict:
    """Prepare the workspace (its world generated when the config names one), train and score every
    (row, seed) run and the training-free floor, write OUT/<name>.{json,md,png}; the payload."""
    started = time.perf_counter()
    sizes = {r.cache_size for r in cfg.rows}  # and the workspace's own, which the floor reads
    overrides = cfg.budget.world_overrides if cfg.world == cfg.budget.world else {}
    prepare(ws, sizes, cfg.workers, progress, cfg.world or None, overrides)
    prepared = time.perf_counter() - started
    jobs = usable_cores() if cfg.jobs < 0 else max(1, cfg.jobs)
    found = _run_all(ws, cfg, jobs, progress)
    payload = summarise(cfg, ws, found)
    # Runs and scores found in WORK are reused: this invocation's minutes cover only what it did (wall clock,
    # `jobs` runs at a time); the training minutes (validation and evaluation excluded) come from the logs.
    payload.update(minutes_this_invocation=(time.perf_counter() - started) / 60, minutes_preparing=prepared / 60,
                   train_minutes_sum=float(sum(r["train_minutes"] for r in found["runs"].values())), jobs=jobs,
                   machine=float_environment())
    payload["written"] = [str(p) for p in write_report(payload, out, cfg.name)]
    return payload


def run_learning(work: str | Path, out: str | Path, cfg: TableConfig | None = None, progress: bool = True) -> dict:
    """`einet study learning`: one table on the study's workspace WORK (the synthetic world made there)."""
    cfg = cfg or TableConfig()
    return run_table(Workspace(Path(work), cfg.scheme), out, cfg, progress)
