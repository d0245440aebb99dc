"""Where the study's episodes run: a Dask cluster (local or remote), this process, or a pool.

``local`` starts a :class:`distributed.LocalCluster` of worker processes with one thread each
(one per core by default); an address (``tcp://host:8786``) joins a running scheduler, e.g. one
started by dask-jobqueue or on Kubernetes, whose workers have qpshare installed.  One task per
episode; results come back in the order they finish.  A worker lost mid-study has its tasks run
again elsewhere by Dask; a task that fails as a whole (its worker lost too often) is handed back
as error rows, so the study completes.  ``serial`` runs in this process (for debugging and as the
reference of the tests); ``pool`` is the process pool the study used before Dask (kept to measure
Dask against it).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator, Sequence
from itertools import islice
from multiprocessing import get_context
from typing import Any

from .config import StudyError
from .tasks import EpisodeTask, _error, run_episode_task

__all__ = ["ENGINES", "run_tasks"]

ENGINES = ("local", "serial", "pool")
"""Scheduler names besides an address."""
Result = tuple[EpisodeTask, list[dict[str, Any]]]

QUIET_WORKERS: dict[str, Any] = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.nanny.pre-spawn-environ": {
        "MALLOC_TRIM_THRESHOLD_": 65536,
        "OMP_NUM_THREADS": 1,
        "MKL_NUM_THREADS": 1,
        "OPENBLAS_NUM_THREADS": 1,
        "NUMBA_NUM_THREADS": 1,
    },
}
"""Dask settings of the local cluster, for workers whose one thread runs pure-Python episodes.

An episode task holds the GIL for seconds.  Every periodic callback of a worker (the
statistical profiler every 10 ms, the event loop's tick monitor every 20 ms, the system monitor
every 0.5 s, the memory monitor every 0.1 s) must take the GIL from the task thread, and on a
machine whose cores are all busy each hand-over waits for the OS to schedule that thread: the
task's CPU time is unchanged, but its wall time grows.  None of these feed anything a study
uses (no dashboard, results of a few rows), so the profiler is off and the monitors slowed
down; heartbeats, which find lost workers, keep Dask's defaults.  One thread per library
(BLAS, OpenMP, numba) as in Dask's defaults, numba added: the worker has one core's share.
"""


def run_tasks(
    tasks: Sequence[EpisodeTask], scheduler: str = "local", workers: int | None = None
) -> Iterator[Result]:
    """Run the tasks; yield each with its rows as it finishes.

    Args:
        tasks: The episodes to run.
        scheduler: ``local``, a scheduler address, ``serial`` or ``pool``.
        workers: Worker processes of ``local`` and ``pool`` (all cores by default).

    Yields:
        (task, rows), in the order the tasks finish.

    Raises:
        StudyError: ``workers`` is given with a scheduler address, or is below 1.
    """
    if workers is not None and workers < 1:
        raise StudyError(f"--workers must be at least 1, not {workers}")
    if not tasks:
        return
    if scheduler == "serial":
        for task in tasks:
            yield task, run_episode_task(task)
    elif scheduler == "pool":
        yield from _pool(tasks, workers or os.cpu_count() or 1)
    else:
        if scheduler != "local" and workers is not None:
            raise StudyError("--workers applies to --scheduler local; a cluster has its own")
        yield from _dask(tasks, scheduler, workers)


def _pool(tasks: Sequence[EpisodeTask], workers: int) -> Iterator[Result]:
    with get_context("spawn").Pool(workers) as pool:
        yield from pool.imap_unordered(_pair, tasks)


def _pair(task: EpisodeTask) -> Result:
    return task, run_episode_task(task)


def _dask(tasks: Sequence[EpisodeTask], scheduler: str, workers: int | None) -> Iterator[Result]:
    import dask
    from dask.base import tokenize
    from distributed import Client, Future, LocalCluster, as_completed

    cluster = None
    environ = {k: os.environ.get(k) for k in _NANNY_ENVIRON}
    if scheduler == "local":
        try:
            with dask.config.set(QUIET_WORKERS):
                cluster = LocalCluster(
                    n_workers=workers or os.cpu_count() or 1,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=":0",
                    silence_logs=logging.ERROR,
                )
        finally:
            _restore_environ(environ)
        client = Client(cluster)
    else:
        client = Client(scheduler, timeout=20)
    try:
        client.wait_for_workers(1)
        pending = iter(tasks)
        running: dict[str, EpisodeTask] = {}

        def submit(task: EpisodeTask) -> Future:
            future = client.submit(
                run_episode_task, task, key=f"{task.name}-{tokenize(task)}", pure=False
            )
            running[future.key] = task
            return future

        def window() -> int:  # a few tasks per thread in flight, as the cluster grows or shrinks
            return max(4 * int(sum(client.nthreads().values())), 8)

        done = as_completed([submit(t) for t in islice(pending, window())])
        for future in done:
            task = running.pop(future.key)
            if future.status == "finished":
                rows = future.result()
            elif future.status == "error":
                rows = task.error_rows(_error(future.exception()))
            else:  # cancelled: the scheduler dropped it
                rows = task.error_rows(f"the scheduler's task ended as {future.status}")
            future.release()
            for nxt in islice(pending, max(window() - len(running), 0)):
                done.add(submit(nxt))
            yield task, rows
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
            _restore_environ(environ)  # a nanny that restarted a worker wrote them again


_NANNY_ENVIRON = (*QUIET_WORKERS["distributed.nanny.pre-spawn-environ"], "PYTHONHASHSEED")


def _restore_environ(saved: dict[str, str | None]) -> None:
    """Undo the variables a nanny writes into this process before it spawns a worker.

    Left set, they would reach every process this one starts later (e.g. the process pool
    measured against Dask in the same run would inherit Dask's malloc and thread settings).
    """
    for key, value in saved.items():
        if value is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = value
