"""What a new user meets first: versions, help, one-line errors, names of runs, strict JSON."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import strict_json

from qpshare import __version__, load_map
from qpshare.apps.cli import main
from qpshare.errors import MapError, QPShareError, ScenarioError
from qpshare.jsonio import dumps, plain, write_json
from qpshare.sim.scenarios import HERE, load_scenario


def _cli(*argv: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "qpshare", *argv], capture_output=True, text=True, cwd=cwd
    )


def test_strict_json_writes_null_for_what_is_not_finite(tmp_path: Path) -> None:
    value = {"a": math.nan, "b": [np.float64(math.inf), -math.inf, np.int64(3)], "c": "x"}
    assert plain(value) == {"a": None, "b": [None, None, 3], "c": "x"}
    path = write_json(tmp_path / "s.json", {"v": np.array([1.0, math.nan])})
    assert strict_json(path) == {"v": [1.0, None]}
    with pytest.raises(TypeError, match="set"):
        dumps({"s": {1, 2}})


def test_the_strict_parser_rejects_nan(tmp_path: Path) -> None:
    (tmp_path / "bad.json").write_text('{"a": NaN}')
    with pytest.raises(ValueError, match="NaN"):
        strict_json(tmp_path / "bad.json")


def test_summaries_are_strict_json(tmp_path: Path) -> None:
    # an autonomous user never drives, so mean_deviation is undefined (NaN before)
    assert main(["run", "paper_room", "--out", str(tmp_path / "run")]) == 0
    summary = strict_json(tmp_path / "run" / "summary.json")
    assert summary["metrics"]["mean_deviation"] is None
    assert summary["metrics"]["reason"] == "goal"
    assert main(["group", "follow_paper_room", "--out", str(tmp_path / "g")]) == 0
    assert strict_json(tmp_path / "g" / "summary.json")["fleet"]["min_separation"] is None


def test_version_and_python_m(tmp_path: Path) -> None:
    proc = _cli("--version", cwd=tmp_path)
    assert proc.returncode == 0 and proc.stdout.strip() == f"qpshare {__version__}"
    assert _cli("navfn", "--help", cwd=tmp_path).returncode == 0


def test_help_lists_scenarios_coordinators_and_benchmarks(tmp_path: Path) -> None:
    run = " ".join(_cli("run", "--help", cwd=tmp_path).stdout.split())
    for name in ("paper_room", "paper_room_user", "corridor_doorway", "willow_corridor"):
        assert name in run
    for name in ("qp-barrier", "qp-limits", "qp-paper"):
        assert name in run
    bench = " ".join(_cli("bench", "--help", cwd=tmp_path).stdout.split())
    assert "navfn: navigation function" in bench and "tick: the parts" in bench
    navfn = " ".join(_cli("navfn", "--help", cwd=tmp_path).stdout.split())
    assert "default: the built-in scenario's; required with a map file" in navfn


def test_navfn_takes_builtin_names_without_a_goal(tmp_path: Path) -> None:
    out = tmp_path / "door.png"
    assert main(["navfn", "corridor_doorway", "--out", str(out)]) == 0
    assert out.stat().st_size > 1000


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["run", "--seed", "-1"], "argument --seed: expected a non-negative integer, got -1"),
        (["run", "--seed", "x"], "argument --seed"),
        (["group", "doorway_formation", "--seed", "-2"], "argument --seed"),
        (["run", "--animate", "x.avi"], "unknown animation format '.avi'"),
    ],
)
def test_bad_options_name_the_option_in_one_line(
    argv: list[str], message: str, tmp_path: Path
) -> None:
    proc = _cli(*argv, cwd=tmp_path)
    assert proc.returncode == 2
    assert message in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "runs").exists()  # refused before anything ran


def test_mp4_without_ffmpeg_says_what_to_do(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from matplotlib.animation import FFMpegWriter

    from qpshare.apps.plotting import animation_writer

    monkeypatch.setattr(FFMpegWriter, "isAvailable", classmethod(lambda cls: False))
    with pytest.raises(QPShareError, match="needs ffmpeg"):
        animation_writer(tmp_path / "x.mp4", 10)
    assert animation_writer(tmp_path / "x.gif", 10) is not None


def test_a_broken_scenario_yaml_is_one_line(tmp_path: Path) -> None:
    (tmp_path / "s.yaml").write_text("name: x\nmap: [paper_room\n  start: [1, 2, 3]\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(tmp_path / "s.yaml")
    assert "\n" not in str(info.value) and "line 3" in str(info.value)
    (tmp_path / "b.yaml").write_bytes(b"\xff\xfe\x00binary")
    with pytest.raises(ScenarioError, match="not UTF-8 text"):
        load_scenario(tmp_path / "b.yaml")


def test_a_map_typo_names_the_key_that_was_probably_meant(real_map: Path, tmp_path: Path) -> None:
    text = real_map.read_text().replace("resolution:", "resolutoin:")
    image = next(line.split(":", 1)[1].strip() for line in text.splitlines() if "image" in line)
    (tmp_path / "m.yaml").write_text(text.replace(image, str(real_map.parent / image)))
    with pytest.raises(MapError, match=r"missing field 'resolution'.*'resolutoin'"):
        load_map(tmp_path / "m.yaml")


def test_runs_are_named_after_the_file_and_never_overwrite_another(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    copy = tmp_path / "paper_room.yaml"  # a copy keeps the YAML name: paper_room
    copy.write_text((HERE / "paper_room.yaml").read_text().replace("duration: 60", "duration: 1"))
    assert main(["run", str(copy)]) == 0
    folder = tmp_path / "runs" / "paper_room-qp-seed0"
    first = json.loads((folder / "summary.json").read_text())
    assert first["source"] == str(copy.resolve())
    assert main(["run", "paper_room"]) == 2  # the built-in would overwrite the copy's results
    assert json.loads((folder / "summary.json").read_text()) == first
    assert main(["run", str(copy)]) == 0  # the same scenario again may
    (tmp_path / "afile").write_text("x")
    assert main(["run", str(copy), "--out", "afile"]) == 2
    other = tmp_path / "mine.yaml"
    other.write_text(copy.read_text())
    assert main(["run", str(other)]) == 0
    assert (tmp_path / "runs" / "mine-qp-seed0" / "summary.json").is_file()


def test_a_deadlock_is_stalled_not_a_timeout() -> None:
    scenario = load_scenario("corridor_doorway")
    from qpshare.sim.world import Circle

    scenario.obstacles = [Circle((8.1, 3.0), 0.3)]  # fills the 0.9 m door
    m = scenario.simulator().run(0).metrics
    assert m["reason"] == "stalled"
    assert m["time"] < scenario.duration - 10.0
