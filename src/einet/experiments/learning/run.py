"""`einet study learning`: every (row, seed) run and the training-free floor, side by side, then the report."""

from __future__ import annotations

import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path

from tqdm import tqdm

from ...machine import float_environment, usable_cores
from .config import CACHE_SIZE, CONTINUES, FLOOR, LearningConfig, row
from .report import summarise, write_report
from .runs import floor_scores, one_run, recall
from .workspace import LearningWorkspace, prepare


def _one_thread() -> None:
    import torch

    torch.set_num_threads(1)


def _run_all(ws: LearningWorkspace, runs: list[tuple[str, int]], jobs: int, progress: bool) -> tuple[dict, dict]:
    """{(row, seed): one_run's result}, {floor model: floor_scores' result}; `jobs` processes at a time, each
    with one torch thread (the small CPU presets gain little from a second one, so runs side by side finish
    sooner, and a run's numbers do not depend on the machine's core count); jobs=1 runs here, in turn."""
    import torch

    # The training-free floor first: minutes, where the runs take an hour or more, and its scores (by condition
    # too) describe the world before any model is trained.
    tasks = [(floor_scores, (ws, name), name) for name in FLOOR]
    tasks += [(one_run, (ws, name, seed, progress and jobs == 1), (name, seed)) for name, seed in runs]
    done, floor = {}, {}

    def keep(key, result) -> None:
        if isinstance(key, str):
            floor[key] = result
            return
        done[key] = result
        tqdm.write(f"{key[0]} seed {key[1]}: test AR@1 {recall(result['test'], 1):.1f}, "
                   f"{result['minutes_this_invocation']:.1f} min")

    if jobs == 1:
        threads = torch.get_num_threads()
        _one_thread()
        try:
            for fn, args, key in tasks:
                keep(key, fn(*args))
        finally:
            torch.set_num_threads(threads)
        return done, floor
    run_in_pool(tasks, jobs, keep, progress)
    return done, floor


def run_in_pool(tasks: list[tuple], jobs: int, keep, progress: bool = True) -> None:
    """Each (fn, args, key) of `tasks` as fn(*args) in `jobs` spawned processes of one torch thread each (not
    daemonic: a run's data loader starts processes of its own); keep(key, result) in this process as each
    finishes. Leaving for any reason (an error, Ctrl-C, the SIGTERM the command turns into an interrupt)
    terminates the processes and waits for them, so no run goes on training, or holding its run's lock, after
    the study; their loading processes exit with them (they watch their parent)."""
    pool = ProcessPoolExecutor(jobs, mp_context=get_context("spawn"), initializer=_one_thread)
    try:
        futures = {pool.submit(fn, *args): key for fn, args, key in tasks}
        for future in tqdm(as_completed(futures), total=len(futures), desc="learning study", disable=not progress):
            keep(futures[future], future.result())
    except BaseException:
        # concurrent.futures has no way to stop running tasks before Python 3.14 (terminate_workers); its
        # processes are terminated directly.
        processes = list(getattr(pool, "_processes", {}).values())
        for process in processes:
            process.terminate()
        for process in processes:
            process.join(timeout=60)
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def run_learning(work: str | Path, out: str | Path, cfg: LearningConfig | None = None, progress: bool = True) -> dict:
    """Prepare WORK, train and score every (row, seed) run and the training-free floor, write
    OUT/<name>.{json,md,png}; the payload."""
    cfg = cfg or LearningConfig()
    started = time.perf_counter()
    sizes = {CACHE_SIZE, *(r.cache_size for r in cfg.rows)}  # the floor reads CACHE_SIZE
    ws = prepare(work, sizes, cfg.workers, progress, cfg.world, cfg.scheme)
    prepared = time.perf_counter() - started
    jobs = usable_cores() if cfg.jobs < 0 else max(1, cfg.jobs)
    # The fusion models' CPU-preset runs take longest: start them first so the cheap ones fill the gaps. A row
    # that continues another runs after it.
    runs = sorted(((r.name, s) for r in cfg.rows for s in cfg.seeds),
                  key=lambda key: (key[0] in CONTINUES, row(key[0]).schedule["preset"] != "cpu"))
    done, floor = _run_all(ws, runs, jobs, progress)
    payload = summarise(cfg, done, floor)
    # Runs and scores found in WORK are reused: this invocation's minutes cover only what it did (wall clock,
    # `jobs` runs at a time); the training minutes (validation and evaluation excluded) come from the logs.
    payload.update(minutes_this_invocation=(time.perf_counter() - started) / 60, minutes_preparing=prepared / 60,
                   train_minutes_sum=float(sum(r["train_minutes"] for r in done.values())), jobs=jobs,
                   machine=float_environment())
    payload["written"] = [str(p) for p in write_report(payload, out, cfg.name)]
    return payload
