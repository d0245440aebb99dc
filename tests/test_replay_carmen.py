"""CARMEN logs: the two real ones (first few hundred scans), synthetic lines of every kind,
and truncated or garbled lines."""

from __future__ import annotations

import gzip
import math
import os
from pathlib import Path

import numpy as np
import pytest

from qpshare.apps.replay.bench import find_shared_log
from qpshare.apps.replay.carmen import read_carmen
from qpshare.apps.replay.reader import read_recording
from qpshare.apps.replay.recording import arc_command, repair_stamps
from qpshare.errors import QPShareError, RecordingError

N = 300


def shared_log(name: str) -> Path:
    path = find_shared_log(name)
    if path is None:
        if os.environ.get("CI"):
            raise RuntimeError(f"the shared CARMEN log '{name}' is missing")
        pytest.skip(f"the shared CARMEN log '{name}' is not in ../shared/logs")
    return path


def raw_laser_lines(path: Path, n: int) -> list[list[str]]:
    out = []
    with gzip.open(path, "rt") as f:
        for line in f:
            if line.startswith("FLASER"):
                out.append(line.split())
                if len(out) == n:
                    break
    return out


def flaser(readings: list[float], pose: tuple[float, float, float], t: float) -> str:
    r = " ".join(f"{v:g}" for v in readings)
    p = " ".join(f"{v:g}" for v in pose)
    return f"FLASER {len(readings)} {r} {p} {p} {t:.6f} host {t:.6f}"


def write(tmp_path: Path, lines: list[str], name: str = "log.txt") -> Path:
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


def straight(n: int, beams: int = 181, t0: float = 10.0, dt: float = 0.1) -> list[str]:
    return [flaser([2.0] * beams, (0.03 * k, 0.0, 0.0), t0 + dt * k) for k in range(n)]


def test_intel_first_scans() -> None:
    path = shared_log("intel")
    rec = read_carmen(path, max_frames=N)
    raw = raw_laser_lines(path, N)
    assert len(rec) == N
    assert rec.laser["beams"] == {180: N}
    a = rec.frames[0].scan.angles
    np.testing.assert_allclose(np.degrees(a), np.arange(-90.0, 90.0, 1.0), atol=1e-9)
    for frame, tokens in zip(rec.frames, raw, strict=True):
        readings = np.array(tokens[2:182], dtype=float)
        marker = readings >= 80.0  # intel's SICK writes 81.83 for "no return"
        assert np.all(np.isinf(frame.scan.ranges[marker]) & (frame.scan.ranges[marker] > 0))
        np.testing.assert_array_equal(frame.scan.ranges[~marker], readings[~marker])
        assert frame.scan.origin == tuple(float(v) for v in tokens[182:185])
        assert frame.raw_stamp == float(tokens[188])
    assert np.sum(np.isinf(np.concatenate([f.scan.ranges for f in rec.frames]))) > 100
    stamps = np.array([f.stamp for f in rec.frames])
    assert np.all(np.diff(stamps) > 0)
    raw_stamps = np.array([f.raw_stamp for f in rec.frames])
    kept = stamps == raw_stamps
    assert kept.mean() > 0.9  # only the stamps out of order or bunched are replaced
    assert rec.stamps["backwards"] == int(np.sum(np.diff(raw_stamps) < 0))
    assert rec.laser["range_max"] == 80.0
    assert rec.commands.startswith("poses")


def test_csail_first_scans() -> None:
    path = shared_log("csail")
    rec = read_carmen(path, max_frames=N)
    assert rec.laser["beams"] == {361: N}
    a = rec.frames[0].scan.angles
    np.testing.assert_allclose(np.degrees(a), np.arange(-90.0, 90.25, 0.5), atol=1e-3)
    assert rec.laser["source"]["resolution"] == "PARAM laser_front_laser_resolution"
    assert rec.laser["range_max"] == 50.0  # PARAM robot_front_laser_max
    raw = raw_laser_lines(path, N)
    for frame, tokens in zip(rec.frames[:50], raw[:50], strict=True):
        readings = np.array(tokens[2:363], dtype=float)
        marker = readings == 81.91
        assert np.all(frame.scan.ranges[marker] == math.inf)
        np.testing.assert_array_equal(frame.scan.ranges[~marker], readings[~marker])
    # the stamps are printed to 10^4 s ("1.13486e+09"): rebuilt from where the printed value
    # changes and the finely stamped PARAM lines, reading ahead past the frames asked for
    assert rec.stamps["regime"] == "rebuilt"
    stamps = np.array([f.stamp for f in rec.frames])
    np.testing.assert_allclose(np.diff(stamps), 3.2664, atol=1e-3)
    assert abs(stamps[0] - 1134863807.66) < 1.0
    full = read_carmen(path)
    np.testing.assert_allclose(stamps, [f.stamp for f in full.frames[:N]])
    speeds = np.array([f.user[0] for f in full.frames if f.user is not None])
    assert 0.25 < np.median(speeds) < 0.4  # the B21r's max_t_vel is 0.5 m/s


def test_beam_counts_angles_and_max_range(tmp_path: Path) -> None:
    for beams, first, last in ((180, -90, 89), (181, -90, 90), (360, -90, 89.5), (361, -90, 90)):
        rec = read_carmen(write(tmp_path, straight(3, beams), f"b{beams}.log"))
        a = np.degrees(rec.frames[0].scan.angles)
        assert len(a) == beams
        assert a[0] == pytest.approx(first)
        assert a[-1] == pytest.approx(last)
    lines = [
        "PARAM laser_front_laser_fov 100",  # degrees
        "PARAM laser_front_laser_resolution 0.25",
        "PARAM robot_front_laser_max 8.0",
        "PARAM robot_frontlaser_offset 0.2",
        flaser([1.0, 8.0, 9.0] + [2.0] * 398, (1.0, 0.0, 0.0), 1.0),
        flaser([2.0] * 401, (1.1, 0.0, 0.0), 1.1),
    ]
    rec = read_carmen(write(tmp_path, lines))
    a = np.degrees(rec.frames[0].scan.angles)
    assert a[0] == pytest.approx(-50.0)
    assert a[-1] == pytest.approx(50.0)
    assert rec.frames[0].scan.ranges[:3].tolist() == [1.0, math.inf, math.inf]
    assert rec.frames[0].pose == pytest.approx((0.8, 0.0, 0.0))  # the laser is 0.2 m ahead
    assert rec.laser["mount"] == [0.2, 0.0, 0.0]


def test_robotlaser1_and_rear_laser(tmp_path: Path) -> None:
    readings = " ".join(["1.5"] * 5)
    lines = [
        f"ROBOTLASER1 0 -0.5 1.0 0.25 20.0 0.01 0 5 {readings} 0 "
        "2.1 3.0 0.5 2.0 3.0 0.5 0.3 0.1 0.5 0.2 0 5.0 host 5.0",
        f"ROBOTLASER1 0 -0.5 1.0 0.25 20.0 0.01 0 5 {readings} 2 7 7 "
        "2.2 3.0 0.5 2.1 3.0 0.5 0.3 0.1 0.5 0.2 0 5.5 host 5.5",
        flaser([1.0] * 181, (0.0, 0.0, 0.0), 5.2),
        "RLASER 3 1 2 3 0 0 3.14159 0 0 0 5.1 host 5.1",
        "RLASER 3 1 2 3 0 0 3.14159 0 0 0 5.3 host 5.3",
    ]
    path = write(tmp_path, lines)
    rec = read_carmen(path)  # ROBOTLASER1 first: it says what its laser is
    assert rec.laser["message"] == "ROBOTLASER1"
    np.testing.assert_allclose(rec.frames[0].scan.angles, [-0.5, -0.25, 0.0, 0.25, 0.5])
    assert rec.frames[0].pose == (2.0, 3.0, 0.5)  # the robot's pose, not the laser's
    assert rec.frames[0].scan.origin == (2.1, 3.0, 0.5)
    assert rec.frames[0].user == (0.3, 0.1)  # its tv and rv
    assert rec.ignored == {"FLASER": 1, "RLASER": 2}
    rear = read_carmen(path, laser="rear")
    assert rear.frames[0].pose[2] == pytest.approx(0.0, abs=1e-5)  # the rear laser looks back
    assert read_carmen(path, laser="FLASER").laser["beams"] == {181: 1}


def test_odometry_commands_when_the_log_has_them(tmp_path: Path) -> None:
    lines = []
    for k in range(4):
        lines.append(f"ODOM {0.1 * k} 0 0 0.25 -0.1 0 {1.0 + k - 0.01:.6f} host 0")
        lines.append(flaser([2.0] * 181, (0.1 * k, 0.0, 0.0), 1.0 + k))
    rec = read_carmen(write(tmp_path, lines))
    assert rec.commands == "odometry (tv, rv)"
    assert all(f.user == (0.25, -0.1) for f in rec.frames)
    assert read_carmen(write(tmp_path, lines), commands="poses").frames[0].user == pytest.approx(
        (0.1, 0.0)
    )


def test_stamps_that_step_back_or_bunch_are_repaired() -> None:
    raw = [0.0, 1.0, 2.0, 1.5, 4.0, 5.0, 5.001, 7.0, 8.0]
    stamps, report = repair_stamps(raw)
    assert report["backwards"] == 1
    assert report["repaired"] == 2
    assert np.all(np.diff(stamps) > 0.4)
    np.testing.assert_allclose(stamps[[0, 1, 2, 4, 7, 8]], np.array(raw)[[0, 1, 2, 4, 7, 8]])
    assert stamps[3] == pytest.approx(3.0)  # the stamp that stepped back
    assert np.sum(stamps[[5, 6]] == [5.0, 5.001]) == 1  # one of the two 1 ms apart
    coarse, report = repair_stamps([1e4] * 3 + [2e4] * 3, resolution=1e4, anchors=[(0.0, 5e3)])
    assert report["regime"] == "rebuilt"
    # anchors: the fine stamp before frame 0, and frame 3 crossing the boundary at 1.5e4
    np.testing.assert_allclose(coarse, 5e3 + 1e4 / 3 * np.arange(6))
    with pytest.raises(ValueError, match="period"):
        repair_stamps([1e4] * 5, resolution=1e4)
    fixed, report = repair_stamps([3.0] * 4, period=0.5)
    np.testing.assert_allclose(fixed, [3.0, 3.5, 4.0, 4.5])


def test_backwards_stamps_in_a_log_are_counted(tmp_path: Path) -> None:
    lines = straight(6)
    lines[3] = flaser([2.0] * 181, (0.09, 0.0, 0.0), 10.05)  # stamped before the scan before it
    rec = read_carmen(write(tmp_path, lines))
    assert rec.stamps["backwards"] == 1
    assert rec.stamps["repaired"] == 1
    assert [f.stamp for f in rec.frames][3] == pytest.approx(10.3)
    assert all(f.user == pytest.approx((0.3, 0.0)) for f in rec.frames)


def test_arc_command() -> None:
    v, w = arc_command((0.0, 0.0, 0.0), (1.0, 1.0, math.pi / 2), 2.0)  # a quarter circle, r=1
    assert w == pytest.approx(math.pi / 4)
    assert v == pytest.approx(math.pi / 4)
    v, w = arc_command((1.0, 0.0, math.pi), (2.0, 0.0, math.pi), 0.5)
    assert (v, w) == pytest.approx((-2.0, 0.0))


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("FLASER 181 " + " ".join(["1.0"] * 100), "truncated FLASER line"),
        (flaser([1.0] * 181, (0.0, 0.0, 0.0), 10.25).replace(" 1 ", " 1.x ", 1), "garbled"),
        ("FLASER 180 " + " ".join(["1.0"] * 181) + " 0 0 0 0 0 0 10.25 host 10.25", "more numbers"),
        (flaser([1.0] * 181, (0.0, math.nan, 0.0), 10.25), "not finite"),
        ("ODOM 1 2", "truncated ODOM line"),
        ("\x00\x13garbage", "no message type"),
        ("FLASER abc", "beam count"),
    ],
)
def test_a_bad_line_names_file_and_line(tmp_path: Path, line: str, message: str) -> None:
    lines = straight(5)
    lines.insert(2, line)
    path = write(tmp_path, lines)
    with pytest.raises(RecordingError, match=message) as info:
        read_carmen(path)
    assert info.value.line == 3
    assert str(info.value).startswith(f"{path}:3: ")
    assert isinstance(info.value, QPShareError)
    assert isinstance(info.value, ValueError)
    rec = read_carmen(path, skip_bad=True)
    assert len(rec) == 5
    assert len(rec.bad) == 1
    assert rec.bad[0].startswith(f"{path}:3: ")


def test_skip_bad_counts_every_bad_line(tmp_path: Path) -> None:
    lines = straight(20)
    for k in (3, 8, 15):
        lines[k] = lines[k][: len(lines[k]) // 2]  # truncated mid-line
    path = write(tmp_path, lines)
    with pytest.raises(RecordingError, match=":4: truncated"):
        read_carmen(path)
    rec = read_carmen(path, skip_bad=True)
    assert len(rec) == 17
    assert [b[len(str(path)) + 1 :].split(":")[0] for b in rec.bad] == ["4", "9", "16"]


def test_a_truncated_gzip_file(tmp_path: Path) -> None:
    data = gzip.compress(("\n".join(straight(400)) + "\n").encode())
    path = tmp_path / "cut.log.gz"
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(RecordingError, match="ends early") as info:
        read_carmen(path)
    assert info.value.line is not None and info.value.line > 1
    rec = read_carmen(path, skip_bad=True)
    assert 0 < len(rec) < 400
    assert len(rec.bad) >= 1


def test_missing_or_empty_recordings(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="no such file"):
        read_recording(tmp_path / "missing.log")
    with pytest.raises(RecordingError, match="no ROBOTLASER1 or FLASER line"):
        read_carmen(write(tmp_path, ["ODOM 0 0 0 0 0 0 1.0 host 1.0"]))
    with pytest.raises(RecordingError, match="give the period"):
        read_carmen(write(tmp_path, straight(4, dt=0.0)))
    rec = read_carmen(write(tmp_path, straight(4, dt=0.0)), period=0.2)
    assert [f.stamp for f in rec.frames] == pytest.approx([10.0, 10.2, 10.4, 10.6])
