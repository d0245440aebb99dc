"""The study's files: the CSV of rows, its sidecar of parameters, and the Parquet copy.

The CSV is appended to and fsynced as each episode finishes, in the order episodes finish, so
an interrupted study loses at most the episodes under way.  Beside it, ``<name>.params.json``
records what the study asked (:class:`~qpshare.apps.study.config.StudyConfig`); a resume that
asks something else is refused, naming the difference.
"""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import IO, Any

from .config import StudyConfig, StudyError

__all__ = [
    "SIDECAR_FORMAT",
    "RowWriter",
    "check_resume",
    "done_keys",
    "sidecar_path",
    "summary_path",
    "write_parquet",
    "write_sidecar",
]

SIDECAR_FORMAT = "qpshare-study/1"


def sidecar_path(csv_path: Path) -> Path:
    """``study.csv`` → ``study.params.json``."""
    return csv_path.with_name(csv_path.stem + ".params.json")


def summary_path(csv_path: Path) -> Path:
    """``study.csv`` → ``study.summary.md``."""
    return csv_path.with_name(csv_path.stem + ".summary.md")


def _fsync_write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    tmp.replace(path)


def check_resume(csv_path: Path, config: StudyConfig, columns: Sequence[str]) -> int:
    """Refuse to append to an output that another study wrote.

    Args:
        csv_path: The CSV.
        config: The study asked now.
        columns: The columns this study writes.

    Returns:
        The episodes per family that the sidecar records (0 without a sidecar).

    Raises:
        StudyError: The CSV has rows but no sidecar, or its sidecar records other parameters
            (the message names them), or its header has other columns.
    """
    side = sidecar_path(csv_path)
    has_rows = csv_path.is_file() and csv_path.stat().st_size > 0
    if not side.is_file():
        if has_rows:
            raise StudyError(
                f"{csv_path} has no record of its parameters ({side.name}), so it cannot be "
                "resumed; use --force-new to start a new file or choose another --out"
            )
        return 0
    try:
        data = json.loads(side.read_text())
        recorded = data["study"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise StudyError(f"{side}: not a study parameters file ({exc})") from exc
    diff = config.difference(recorded)
    if diff is not None:
        raise StudyError(
            f"{csv_path} was run with other parameters: {diff}; "
            "rerun with the file's parameters to resume, or use --force-new"
        )
    if has_rows:
        with csv_path.open(newline="") as f:
            header = next(csv.reader(f), [])
        if tuple(header) != tuple(columns):
            raise StudyError(f"{csv_path}: its columns are not this study's; use --force-new")
    episodes = recorded.get("episodes", 0)
    return episodes if isinstance(episodes, int) and not isinstance(episodes, bool) else 0


def write_sidecar(csv_path: Path, config: StudyConfig, extra: dict[str, Any]) -> Path:
    """Write (fsynced, atomically) the sidecar of the study.

    Args:
        csv_path: The CSV.
        config: The study.
        extra: What else to record (columns, qpshare's version, ...), not compared on resume.

    Returns:
        The sidecar's path.
    """
    side = sidecar_path(csv_path)
    body = {"format": SIDECAR_FORMAT, "csv": csv_path.name, "study": config.to_json(), **extra}
    _fsync_write(side, json.dumps(body, indent=2) + "\n")
    return side


def done_keys(
    csv_path: Path, columns: Sequence[str], expected: Sequence[Sequence[Sequence[str]]]
) -> set[int]:
    """Tasks whose rows are all in the CSV already.

    A study killed while writing can leave an episode with some of its rows, or a cut last line;
    such rows are dropped (the file is rewritten without them, atomically) and the episode runs
    again, so no episode is lost or counted twice.

    Args:
        csv_path: The CSV.
        columns: Its columns.
        expected: For each task, the run keys it writes (its key columns as the CSV spells them).

    Returns:
        The indices (in ``expected``) of the tasks that are done.
    """
    if not csv_path.is_file() or csv_path.stat().st_size == 0 or not expected:
        return set()
    n_key = len(expected[0][0])
    with csv_path.open(newline="") as f:
        reader = csv.reader(f)
        next(reader, None)
        lines = list(reader)
    rows = [r for r in lines if len(r) == len(columns)]
    have = {tuple(r[:n_key]) for r in rows}
    done: set[int] = set()
    keep: set[tuple[str, ...]] = set()
    for i, keys in enumerate(expected):
        ks = [tuple(k) for k in keys]
        if all(k in have for k in ks):
            done.add(i)
            keep.update(ks)
    kept = [r for r in rows if tuple(r[:n_key]) in keep]
    if len(kept) != len(lines):
        tmp = csv_path.with_name(csv_path.name + ".tmp")
        with tmp.open("w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(columns)
            writer.writerows(kept)
            f.flush()
            os.fsync(f.fileno())
        tmp.replace(csv_path)
    return done


class RowWriter:
    """Appends rows to the CSV, each batch flushed and fsynced before the next."""

    def __init__(self, csv_path: Path, columns: Sequence[str]) -> None:
        new = not csv_path.is_file() or csv_path.stat().st_size == 0
        self._file: IO[str] = csv_path.open("a", newline="")
        self._writer = csv.DictWriter(self._file, fieldnames=list(columns))
        if new:
            self._writer.writeheader()
            self._sync()

    def _sync(self) -> None:
        self._file.flush()
        os.fsync(self._file.fileno())

    def write(self, rows: Iterable[dict[str, Any]]) -> None:
        """Append one episode's rows and fsync them."""
        self._writer.writerows(rows)
        self._sync()

    def close(self) -> None:
        """Close the file."""
        self._file.close()

    def __enter__(self) -> RowWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def write_parquet(csv_path: Path) -> Path:
    """A Parquet copy of the CSV with typed columns (needs pyarrow: ``pip install '.[parquet]'``).

    Args:
        csv_path: The CSV.

    Returns:
        ``<name>.parquet`` beside it.

    Raises:
        StudyError: pyarrow is not installed.
    """
    try:
        import pyarrow  # noqa: F401
    except ImportError as exc:
        raise StudyError(
            "--parquet needs pyarrow: pip install 'qpshare[parquet]' (or pip install pyarrow)"
        ) from exc
    from qpshare.apps.analysis import load_results

    out = csv_path.with_suffix(".parquet")
    with csv_path.open(newline="") as f:
        header = next(csv.reader(f))
    load_results(csv_path)[header].to_parquet(out, index=False)
    return out
