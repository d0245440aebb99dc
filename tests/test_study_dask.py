"""The study on a Dask cluster: the same rows as a serial run, even when a worker is lost."""

from __future__ import annotations

import csv
import os
import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from qpshare.apps.study import run_study

distributed = pytest.importorskip("distributed")

KW: dict[str, Any] = {
    "families": ["room", "corridor"],
    "episodes": 3,
    "users": ["autonomous", "consistent"],
    "coordinators": ["paper", "qp-barrier"],
    "time_limit": 10.0,
    "progress": False,
}
CLOCK = {"wall_time", "solve_time_median", "solve_time_p99"}  # this machine, not the episode


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def _content(rows: list[dict[str, str]]) -> list[tuple[tuple[str, str], ...]]:
    """The rows without the clock columns, in a canonical order (rows come as they finish)."""
    return sorted(tuple((k, v) for k, v in r.items() if k not in CLOCK) for r in rows)


@pytest.fixture(scope="module")
def cluster() -> Iterator[Any]:
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
    ) as c:
        yield c


def test_a_study_survives_a_lost_worker_and_matches_the_serial_run(
    cluster: Any, tmp_path: Path
) -> None:
    serial = _rows(run_study(tmp_path / "serial.csv", scheduler="serial", **KW))
    assert len(serial) == 2 * 3 * 2 * 2
    out = tmp_path / "dask.csv"
    with distributed.Client(cluster) as client:
        pids: dict[str, int] = client.run(os.getpid)
    killed: list[int] = []

    def kill_one_worker_mid_way() -> None:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if out.is_file() and len(out.read_text().splitlines()) > 1 + 4:  # one episode in
                victim = next(iter(pids.values()))
                os.kill(victim, signal.SIGKILL)
                killed.append(len(out.read_text().splitlines()) - 1)
                return
            time.sleep(0.02)

    killer = threading.Thread(target=kill_one_worker_mid_way)
    killer.start()
    run_study(out, scheduler=cluster.scheduler_address, **KW)
    killer.join()
    assert killed, "no worker was killed"
    assert killed[0] < len(serial), "the study had finished before the worker was lost"
    rows = _rows(out)
    assert [r["error"] for r in rows] == [""] * len(serial)
    assert _content(rows) == _content(serial)
    # the same study again on the cluster (with its worker back) runs nothing more
    before = out.read_text()
    run_study(out, scheduler=cluster.scheduler_address, **KW)
    assert out.read_text() == before


def test_a_local_cluster_writes_the_rows_of_the_serial_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # the nanny sets these in its own process before it spawns a worker; the study must undo it
    nanny_env = ("MALLOC_TRIM_THRESHOLD_", "OMP_NUM_THREADS", "NUMBA_NUM_THREADS", "PYTHONHASHSEED")
    for key in nanny_env:
        monkeypatch.delenv(key, raising=False)
    kw = {**KW, "episodes": 1}
    serial = _rows(run_study(tmp_path / "serial.csv", scheduler="serial", **kw))
    local = _rows(run_study(tmp_path / "local.csv", scheduler="local", workers=2, **kw))
    assert _content(local) == _content(serial)
    assert [k for k in nanny_env if k in os.environ] == []


def test_a_task_lost_with_its_worker_too_often_is_recorded_and_the_study_goes_on(
    tmp_path: Path,
) -> None:
    import dask

    kw = {**KW, "episodes": 2}
    out = tmp_path / "lost.csv"
    with (
        dask.config.set({"distributed.scheduler.allowed-failures": 0}),
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
        ) as c,
    ):
        watcher = distributed.Client(c)
        pids: dict[str, int] = watcher.run(os.getpid)

        def kill_a_busy_worker_once_one_episode_is_in() -> None:
            # the victim must hold a task: a worker killed idle loses nothing
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline:
                if out.is_file() and len(out.read_text().splitlines()) > 1 + 4:
                    busy = [a for a, keys in watcher.processing().items() if keys and a in pids]
                    if busy:
                        os.kill(pids[busy[0]], signal.SIGKILL)
                        return
                time.sleep(0.02)

        killer = threading.Thread(target=kill_a_busy_worker_once_one_episode_is_in)
        killer.start()
        try:
            run_study(out, scheduler=c.scheduler_address, **kw)
        finally:
            killer.join()
            watcher.close()
    rows = _rows(out)
    assert len(rows) == 2 * 2 * 2 * 2
    lost = [r for r in rows if r["error"]]
    assert lost, "no task was lost with its worker"
    assert all(r["error"].startswith("KilledWorker") for r in lost)
    assert all(r["reached"] == "" for r in lost)
    assert len(lost) % 4 == 0  # whole episodes (2 users x 2 coordinators)
