"""The study runner: seeded, paired episodes; an interrupted batch resumes without loss."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import pytest

from qpshare import QPShareError
from qpshare.apps.study import COLUMNS, plan_episode, run_study

KW: dict[str, Any] = {
    "families": ["room", "corridor"],
    "episodes": 2,
    "users": ["autonomous", "consistent"],
    "coordinators": ["paper", "qp-barrier"],
    "workers": 1,
    "progress": False,
}


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def _key(r: dict[str, str]) -> tuple[str, ...]:
    return (r["family"], r["episode"], r["user"], r["coordinator"])


def _metrics(rows: list[dict[str, str]]) -> dict[tuple[str, ...], dict[str, str]]:
    clock = {"wall_time", "solve_time_median", "solve_time_p99"}  # this machine, not the episode
    return {_key(r): {k: v for k, v in r.items() if k not in clock} for r in rows}


def test_episodes_are_seeded_and_paired() -> None:
    a, b = plan_episode("room", 3), plan_episode("room", 3)
    assert a.spec == b.spec
    assert plan_episode("room", 4).spec != a.spec
    assert plan_episode("room", 3, base_seed=1).spec != a.spec


def test_an_interrupted_study_resumes_without_repeating_or_losing(tmp_path: Path) -> None:
    full = run_study(tmp_path / "full.csv", **KW)
    reference = _rows(full)
    assert len(reference) == 2 * 2 * 2 * 2
    assert list(reference[0]) == list(COLUMNS)
    # interrupt: keep one complete episode, half of another, and a line cut in the middle
    cut = tmp_path / "cut.csv"
    lines = full.read_text().splitlines(keepends=True)
    by_episode: dict[tuple[str, str], list[str]] = {}
    for line, row in zip(lines[1:], reference, strict=True):
        by_episode.setdefault((row["family"], row["episode"]), []).append(line)
    episodes = list(by_episode.values())
    cut.write_text(lines[0] + "".join(episodes[0]) + "".join(episodes[1][:2]) + episodes[1][2][:25])
    run_study(cut, **KW)
    resumed = _rows(cut)
    assert len(resumed) == len(reference)
    assert len({_key(r) for r in resumed}) == len(resumed)
    assert _metrics(resumed) == _metrics(reference)
    # a finished study runs nothing more
    before = cut.read_text()
    run_study(cut, **KW)
    assert cut.read_text() == before


def test_bad_names_are_rejected(tmp_path: Path) -> None:
    with pytest.raises(QPShareError, match="unknown coordinator"):
        run_study(tmp_path / "x.csv", **{**KW, "coordinators": ["magic"]})
    with pytest.raises(QPShareError, match="unknown user"):
        run_study(tmp_path / "x.csv", **{**KW, "users": ["telepathic"]})
