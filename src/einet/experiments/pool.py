"""Runs side by side: each task in a spawned process of one torch thread, the results back in this one."""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context

from tqdm import tqdm


def one_thread() -> None:
    import torch

    torch.set_num_threads(1)


def run_in_pool(tasks: list[tuple], jobs: int, keep, progress: bool = True) -> None:
    """Each (fn, args, key) of `tasks` as fn(*args) in `jobs` spawned processes of one torch thread each (not
    daemonic: a run's data loader starts processes of its own); keep(key, result) in this process as each
    finishes. Leaving for any reason (an error, Ctrl-C, the SIGTERM the command turns into an interrupt)
    terminates the processes and waits for them, so no run goes on training, or holding its run's lock, after
    the study; their loading processes exit with them (they watch their parent)."""
    pool = ProcessPoolExecutor(jobs, mp_context=get_context("spawn"), initializer=one_thread)
    try:
        futures = {pool.submit(fn, *args): key for fn, args, key in tasks}
        for future in tqdm(as_completed(futures), total=len(futures), desc="runs", disable=not progress):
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
