"""``qpshare replay`` end to end, the robot's geometry, and the benchmark."""

from __future__ import annotations

import contextlib
import csv
import gzip
import io
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
from test_replay_carmen import shared_log

from qpshare.apps.cli import main
from qpshare.apps.replay.bench import bench_replay, bench_report, synthetic_log
from qpshare.apps.replay.geometry import ROBOTS, parse_geometry
from qpshare.apps.replay.run import COLUMNS
from qpshare.errors import ScenarioError

KEYS = {
    "scans",
    "modified",
    "material",
    "stopped",
    "stop_reasons",
    "decide_p50_us",
    "decide_p99_us",
    "stops_with_return_inside",
    "bad_lines",
    "stamps",
    "laser",
    "robot",
}


def _strict(text: str) -> dict[str, object]:
    def no_constant(name: str) -> None:
        raise ValueError(f"{name} in summary.json")

    out: dict[str, object] = json.loads(text, parse_constant=no_constant)
    return out


def test_replay_a_log_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = shared_log("csail")
    out = tmp_path / "csail"
    argv = [
        "replay",
        str(log),
        "--chair",
        "pioneer",
        "--out",
        str(out),
        "--max-scans",
        "200",
        "--write-bag",
        str(tmp_path / "cmd.bag"),
    ]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "materially" in printed and "wrote" in printed
    summary = _strict((out / "summary.json").read_text())
    assert set(summary) >= KEYS
    assert summary["scans"] == 200
    assert summary["laser"]["beams"] == {"361": 200}  # type: ignore[index]
    assert 0.0 <= summary["material"] <= summary["modified"] <= 1.0  # type: ignore[operator]
    rows = list(csv.DictReader((out / "replay.csv").open()))
    assert len(rows) == 200
    assert tuple(rows[0]) == COLUMNS
    assert {r["mode"] for r in rows} <= {"manual", "obstacle_projected", "stopped", "limited"}
    assert (out / "replay.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "cmd.bag").stat().st_size > 1000


def test_replay_a_bag_and_the_paper_coordinator(tmp_path: Path) -> None:
    log = shared_log("intel")
    assert main(["replay", str(log), "--max-scans", "60", "--out", str(tmp_path / "a"),
                 "--no-figure", "--write-bag", str(tmp_path / "bag")]) == 0  # fmt: skip
    assert not (tmp_path / "a" / "replay.png").exists()
    # the written bag has no LaserScan: it is no recording
    assert main(["replay", str(tmp_path / "bag"), "--out", str(tmp_path / "b")]) == 2
    from qpshare.apps.replay.carmen import read_carmen
    from qpshare.apps.replay.rosbag_write import write_bag

    write_bag(read_carmen(log, max_frames=60), tmp_path / "part")
    out = tmp_path / "c"
    argv = ["replay", str(tmp_path / "part"), "--coordinator", "paper", "--out", str(out)]
    assert main([*argv, "--chair", "radius=0.25,d=0.1,laser_offset=0"]) == 0
    summary = _strict((out / "summary.json").read_text())
    assert summary["kind"] == "ros2"
    assert summary["coordinator"] == "paper"
    assert summary["robot"]["mount"] == [0.0, 0.0, 0.0]  # type: ignore[index]


def test_skip_bad_is_counted_in_the_summary(tmp_path: Path) -> None:
    log = shared_log("intel")
    lines = []
    with gzip.open(log, "rt") as f:
        for k, line in enumerate(f):
            lines.append(line)
            if k > 3000:
                break
    flaser = [i for i, line in enumerate(lines) if line.startswith("FLASER")]
    lines[flaser[5]] = lines[flaser[5]][:300] + "\n"  # truncated
    lines[flaser[9]] = lines[flaser[9]].replace(" ", " #", 40)  # garbled
    bad = tmp_path / "bad.log"
    bad.write_text("".join(lines))
    proc = subprocess.run(
        [sys.executable, "-m", "qpshare", "replay", str(bad), "--out", str(tmp_path / "x")],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip() == proc.stderr.strip().splitlines()[0]  # one line, no traceback
    assert f"{bad}:{flaser[5] + 1}: truncated FLASER line" in proc.stderr
    out = tmp_path / "skipped"
    assert main(["replay", str(bad), "--skip-bad", "--out", str(out), "--no-figure"]) == 0
    summary = _strict((out / "summary.json").read_text())
    assert summary["bad_lines"] == 2
    assert summary["scans"] == len(flaser) - 2
    examples = summary["bad_line_examples"]
    assert isinstance(examples, list) and f":{flaser[9] + 1}: garbled" in examples[1]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--chair", "radius=-1"], "radius"),
        (["--chair", "wheel=2"], "unknown"),
        (["--chair", "tank"], "unknown robot"),
        (["--coordinator", "nope"], "unknown coordinator"),
        (["--scan-topic", "/scan"], "applies to ROS bags only"),
        (["--max-scans", "0"], "positive"),
    ],
)
def test_bad_options_are_one_line_errors(
    argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log = synthetic_log(tmp_path / "s.log.gz", scans=5)
    assert main(["replay", str(log), "--out", str(tmp_path / "o"), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert len(err.strip().splitlines()) == 1


def test_geometry_from_presets_files_and_options(tmp_path: Path) -> None:
    assert parse_geometry(None).chair == ROBOTS["chair"]
    g = parse_geometry("pioneer,v_max=0.5")
    assert g.chair.radius == 0.25 and g.chair.v_max == 0.5 and g.mount is None
    g = parse_geometry("radius=0.3,laser_offset=0.12,laser_yaw_deg=90")
    assert g.chair.radius == 0.3
    assert g.mount == pytest.approx((0.12, 0.0, 1.5707963))
    f = tmp_path / "robot.yaml"
    f.write_text("base: pioneer\nradius: 0.27\nd: 0.12\n")
    g = parse_geometry(str(f))
    assert (g.chair.radius, g.chair.d, g.chair.v_max) == (0.27, 0.12, ROBOTS["pioneer"].v_max)
    f.write_text("robot:\n  radius: 0.3\n  omega: 2\n")
    with pytest.raises(ScenarioError, match=r"robot\.yaml: field 'omega'"):
        parse_geometry(str(f))
    with pytest.raises(ScenarioError, match="expected a number"):
        parse_geometry("radius=big")


def test_replay_speed_on_361_beam_scans(tmp_path: Path) -> None:
    path = synthetic_log(tmp_path / "s.log.gz", scans=150)
    r = bench_replay(path, repeats=1)
    assert r["scans"] == 150 and r["beams"] == [361]
    assert r["replay"] > 500  # scans/s of CPU time: 4000-5000 measured; a loose floor here
    assert "target >= 2000" in bench_report(r)


def test_the_docs_example_runs_as_printed(tmp_path: Path) -> None:
    log = shared_log("intel")
    from conftest import ROOT

    text = (ROOT / "docs" / "replay.md").read_text()
    (block,) = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    code = block.replace("../shared/logs/intel/intel-corrected.log.gz", str(log))
    code = code.replace('"runs/', f'"{tmp_path}/')
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "docs/replay.md", "exec"), {})
    expected = [line.split("# ", 1)[1] for line in block.splitlines() if line.startswith("print(")]
    assert out.getvalue().splitlines() == expected
    assert (tmp_path / "replay-intel" / "summary.json").is_file()
