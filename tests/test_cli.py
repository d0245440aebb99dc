from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from qpshare.apps.cli import main


def test_navfn_on_the_builtin_room(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "fig7.png"
    assert main(["navfn", "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "wrote" in capsys.readouterr().out


def test_navfn_on_a_real_map(real_map: Path, tmp_path: Path) -> None:
    import numpy as np

    from qpshare import load_map

    grid = load_map(real_map)
    free = np.argwhere(grid.distance_to_boxes() > 0.35 + 1e-9)
    goal = grid.cell_to_world(free[len(free) // 2])
    out = tmp_path / "real.png"
    assert (
        main(["navfn", str(real_map), "--goal", str(goal[0]), str(goal[1]), "--out", str(out)]) == 0
    )
    assert out.stat().st_size > 10_000


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["navfn", "--goal", "50", "50"], "outside"),
        (["navfn", "--goal", "2.2", "1.7"], "inside an obstacle"),
        (["navfn", "missing.yaml", "--goal", "1", "1"], "not found"),
        (["navfn", "--goal", "1"], "expected 2 arguments"),
        (["navfn", "--goal", "a", "b"], "invalid float"),
        (["navfn", "--radius", "0.7", "--start", "2", "4"], "cannot be reached"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_errors_are_one_line_without_traceback(
    argv: list[str], message: str, tmp_path: Path
) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "qpshare.apps.cli", *argv],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert proc.returncode == 2
    assert message in proc.stderr
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 or "usage" in proc.stderr


def test_bench_navfn_prints_the_ratio(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "navfn", "--size", "150", "--repeats", "1"]) == 0
    out = capsys.readouterr().out
    assert "ratio scipy / qpshare" in out


def test_bench_behaviours_prints_every_figure(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "behaviours", "--problems", "40"]) == 0
    out = capsys.readouterr().out
    for name in ("symbolic (buffer)", "ordinary CasADi call", "decision, no behaviours"):
        assert name in out


def test_group_writes_every_chair_and_the_band(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "door"
    assert main(["group", "doorway_formation", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "leader: goal" in text and "follower: goal" in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["fleet"]["chair_collisions"] == 0
    assert summary["chairs"]["follower"]["slack_ticks"] > 0
    assert summary["band"]["max"] > summary["band"]["hi"]  # the door makes the formation give way
    for name in ("leader.csv", "follower.csv", "figure.png"):
        assert (out / name).stat().st_size > 1000
    off = tmp_path / "off"
    assert main(["group", "doorway_formation", "--no-behaviours", "--out", str(off)]) == 0
    assert json.loads((off / "summary.json").read_text())["chairs"]["follower"]["slack_ticks"] == 0
