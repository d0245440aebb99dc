"""Running (or resuming) a study: plan its tasks, skip the done ones, write rows as they finish."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import replace
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from .config import StudyConfig, StudyError
from .engine import ENGINES, Result, run_tasks
from .episodes import FAMILIES, STUDY_COORDINATORS, USERS
from .output import (
    RowWriter,
    check_resume,
    done_keys,
    sidecar_path,
    summary_path,
    write_parquet,
    write_sidecar,
)
from .tasks import columns, tasks_of

__all__ = ["run_study", "write_summary"]


def _qpshare_version() -> str:
    try:
        return version("qpshare")
    except PackageNotFoundError:  # pragma: no cover - a source checkout without install
        return "unknown"


def run_study(
    out: str | Path = "runs/study.csv",
    *,
    families: Sequence[str] = tuple(FAMILIES),
    episodes: int = 200,
    users: Sequence[str] = USERS,
    coordinators: Sequence[str] = STUDY_COORDINATORS,
    seed: int = 0,
    grid: Mapping[str, Sequence[float]] | None = None,
    time_limit: float | None = None,
    scheduler: str = "local",
    workers: int | None = None,
    force_new: bool = False,
    parquet: bool = False,
    progress: bool = True,
) -> Path:
    """Run (or resume) the study, appending rows to a CSV as episodes finish.

    Beside the CSV it writes ``<name>.params.json`` (what the study asked: a resume that asks
    something else is refused), ``<name>.summary.md`` (the table by coordinator) and, with
    ``parquet``, ``<name>.parquet``.

    Args:
        out: CSV file; episodes already in it are not run again.
        families: Map families.
        episodes: Episodes per family (each is run by every user and coordinator); a resume may
            ask for more than the file has (and asking fewer runs nothing and drops nothing).
        users: User models.
        coordinators: Coordinator names of :data:`qpshare.sim.scenarios.COORDINATORS`.
        seed: Seed of the study.
        grid: Coordinator parameters to sweep, name to values (see
            :mod:`qpshare.apps.study.config`); each combination is run and is a column.
        time_limit: Cap on every episode's duration [s] (None: the planned duration).
        scheduler: ``local`` (a Dask cluster of this machine's cores), a Dask scheduler address,
            ``serial`` (this process) or ``pool`` (the former process pool).
        workers: Worker processes of ``local`` and ``pool`` (all cores by default).
        force_new: Start a new file over an existing one (its sidecar, summary and Parquet go).
        parquet: Also write a Parquet copy (needs pyarrow).
        progress: Show a progress bar with the ETA.

    Returns:
        The CSV path.

    Raises:
        StudyError: An invalid option, or a resume whose parameters differ from the file's.
    """
    config = StudyConfig(
        tuple(families),
        episodes,
        tuple(users),
        tuple(coordinators),
        seed,
        time_limit,
        {k: tuple(v) for k, v in (grid or {}).items()},
    )
    if workers is not None and (isinstance(workers, bool) or workers < 1):
        raise StudyError(f"--workers must be at least 1, not {workers}")
    if not scheduler or (scheduler not in ENGINES and ":" not in scheduler):
        raise StudyError(
            f"--scheduler: expected {', '.join(ENGINES)} or an address such as "
            f"tcp://host:8786, not '{scheduler}'"
        )
    if parquet:
        try:
            import pyarrow  # noqa: F401
        except ImportError as exc:
            raise StudyError("--parquet needs pyarrow: pip install 'qpshare[parquet]'") from exc
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    cols = columns(tuple(config.grid))
    if force_new:
        for p in (path, sidecar_path(path), summary_path(path), path.with_suffix(".parquet")):
            p.unlink(missing_ok=True)
    recorded = check_resume(path, config, cols)
    # a file with more episodes than asked keeps them: they count as done, not as cut rows
    span = replace(config, episodes=max(config.episodes, recorded))
    tasks = tasks_of(span)
    done = done_keys(path, cols, [t.keys() for t in tasks])
    write_sidecar(path, span, {"columns": list(cols), "qpshare": _qpshare_version()})
    asked = [i for i, t in enumerate(tasks) if t.episode < config.episodes]
    todo = [tasks[i] for i in asked if i not in done]
    with RowWriter(path, cols) as writer:
        results = run_tasks(todo, scheduler, workers)
        for _, rows in _progress(results, len(asked), len(asked) - len(todo), progress):
            writer.write(rows)
    write_summary(path)
    if parquet:
        write_parquet(path)
    return path


def write_summary(csv_path: Path) -> str:
    """Write ``<name>.summary.md`` beside the CSV and return its table.

    Args:
        csv_path: The study's CSV.

    Returns:
        The markdown table by coordinator (see :func:`qpshare.apps.analysis.coordinator_table`).
    """
    from qpshare.apps.analysis import coordinator_table, load_results

    table = coordinator_table(load_results(csv_path))
    summary_path(csv_path).write_text(f"# {csv_path.name}: by coordinator\n\n{table}")
    return table


def _progress(items: Iterable[Result], total: int, initial: int, show: bool) -> Iterable[Any]:
    if not show:
        return items
    from tqdm import tqdm

    bar: Iterable[Any] = tqdm(
        items, total=total, initial=initial, unit="episode", desc="study", smoothing=0.1
    )
    return bar
