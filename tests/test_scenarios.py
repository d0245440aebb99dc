from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml
from conftest import map_yamls

from qpshare import ScenarioError
from qpshare.apps.cli import main
from qpshare.sim.scenarios import BUILTIN_SCENARIOS, load_scenario

GOOD: dict[str, Any] = {
    "map": "paper_room",
    "start": [1.0, 4.0, 0.0],
    "goal": [8.5, 3.2],
    "obstacles": [{"circle": {"center": [4.39, 5.21], "radius": 0.3}}],
    "user": {"type": "autonomous"},
    "coordinator": {"type": "qp"},
}


def test_the_builtin_scenarios_are_there_and_load() -> None:
    assert set(BUILTIN_SCENARIOS) >= {
        "paper_room",
        "paper_room_user",
        "corridor_doorway",
        "willow_corridor",
    }
    for name in BUILTIN_SCENARIOS:
        if name == "willow_corridor" and not map_yamls():
            continue
        scenario = load_scenario(name)
        assert scenario.navigation() is not None
        assert scenario.description


def _bad(tmp_path: Path, data: Any, field: str) -> None:
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ScenarioError, match=rf"s\.yaml: field '{field}'"):
        load_scenario(path)


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"map": "atlantis"}, "map"),
        ({"map": "missing.yaml"}, "map"),
        ({"start": [1.0, 4.0]}, "start"),
        ({"start": [1.0, "x", 0.0]}, "start"),
        ({"goal": [20.0, 20.0]}, "goal"),
        ({"goal": [2.2, 1.7]}, "goal"),
        (
            {"obstacles": [{"circle": {"center": [1, 1], "radius": -1}}]},
            r"obstacles\[0\]\.circle\.radius",
        ),
        ({"obstacles": [{"square": {}}]}, r"obstacles\[0\]"),
        (
            {
                "obstacles": [
                    {"circle": {"center": [1, 1], "radius": 0.2, "speed": 1.0, "waypoints": 3}}
                ]
            },
            r"obstacles\[0\]\.circle\.waypoints",
        ),
        ({"user": {"type": "telepathic"}}, r"user\.type"),
        ({"user": {"type": "goal_directed"}}, r"user\.target"),
        ({"user": {"type": "autonomous", "noise": -1}}, r"user\.noise"),
        ({"coordinator": {"type": "qp", "backend": "magic"}}, r"coordinator\.backend"),
        ({"coordinator": {"type": "paper", "stop_rule": "none"}}, r"coordinator\.stop_rule"),
        ({"coordinator": {"type": "qp", "delta": 0}}, r"coordinator\.delta"),
        ({"tick": -0.05}, "tick"),
        ({"seed": -3}, "seed"),
        ({"colour": "red"}, "colour"),
        ({"robot": {"radius": 0}}, r"robot\.radius"),
    ],
)
def test_every_bad_field_is_named(tmp_path: Path, change: dict[str, Any], field: str) -> None:
    _bad(tmp_path, {**GOOD, **change}, field)


def test_missing_and_malformed_files(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="not found"):
        load_scenario(tmp_path / "nope.yaml")
    (tmp_path / "x.yaml").write_text("map: [unclosed")
    with pytest.raises(ScenarioError, match="not valid YAML"):
        load_scenario(tmp_path / "x.yaml")
    _bad(tmp_path, {k: v for k, v in GOOD.items() if k != "start"}, "start")


def test_run_writes_log_summary_and_plot(tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert (
        main(["run", "paper_room", "--coordinator", "paper", "--seed", "2", "--out", str(out)]) == 0
    )
    summary = json.loads((out / "summary.json").read_text())
    assert summary["seed"] == 2
    assert summary["metrics"]["reached"]
    assert (out / "trajectory.csv").read_text().startswith("time,x,y")
    assert (out / "trajectory.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["run", "atlantis"], "scenario not found"),
        (["run", "--coordinator", "magic"], "invalid choice"),
        (["run", "--coordinator", "paper", "--backend", "exact"], "QP coordinator only"),
        (["run", "--backend", "magic"], "unknown backend"),
    ],
)
def test_run_errors_are_one_line(argv: list[str], message: str, tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "qpshare.apps.cli", *argv],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert proc.returncode == 2
    assert message in proc.stderr
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_run_animates_the_chair(tmp_path: Path) -> None:
    from PIL import Image

    from qpshare.apps.plotting import animate_run

    scenario = load_scenario("paper_room")
    sim = scenario.simulator()
    sim.duration = 2.0
    out = animate_run(sim, tmp_path / "run.gif", seed=0, every=5, goal=scenario.goal)
    with Image.open(out) as gif:
        assert getattr(gif, "n_frames", 1) == 8  # 40 ticks, one frame every 5
        assert gif.size[0] > 400
