"""From a CARMEN log's parsed lines to frames: stamps repaired, poses, commands.

See :mod:`.carmen` for the formats.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from qpshare.apps.replay._carmen_lines import (
    _UNIT,
    DEFAULT_RANGE_MAX,
    _digits,
    _Laser,
    _resolution,
    beam_angles,
)
from qpshare.apps.replay.recording import (
    Frame,
    Recording,
    commands_from_poses,
    is_coarse,
    repair_stamps,
)
from qpshare.control.chair import axle_from_sensor
from qpshare.control.scan import Scan
from qpshare.errors import RecordingError


def _tail_stamps(
    lines: Iterator[tuple[int, str]], kind: str, stamped: list[tuple[int, float, str]]
) -> list[tuple[int, float, int]]:
    """Stamps of the rest of a log cut short, read cheaply, to rebuild coarse stamps.

    Appends the finely stamped ODOM and PARAM lines to ``stamped``; returns (line, stamp,
    digits) of each further ``kind`` line.  A line that cannot be read is passed over.
    """
    out: list[tuple[int, float, int]] = []
    try:
        for lineno, text in lines:
            head = text[:12]
            if not head.startswith((kind, "ODOM", "PARAM")):
                continue
            fields = text.rsplit(None, 3)
            try:
                if head.startswith(kind + " "):
                    out.append((lineno, float(fields[-3]), _digits(fields[-3])))
                elif head.startswith("ODOM"):
                    stamped.append((lineno, float(fields[-3]), fields[-3]))
                else:
                    parts = text.split()
                    if len(parts) > 3:
                        stamped.append((lineno, float(parts[3]), parts[3]))
            except (ValueError, IndexError):
                continue
    except RecordingError:
        pass
    return out


@dataclass
class _Parsed:
    """What the pass over the lines found."""

    rows: list[_Laser]
    kind: str
    params: dict[str, tuple[str, int]]
    odom: list[tuple[int, float, float]]
    stamped: list[tuple[int, float, str]]
    bad: list[str]
    ignored: dict[str, int]
    skip_bad: bool
    tail: list[tuple[int, float, int]] = field(default_factory=list)

    def param(self, p: Path, name: str, angle: bool = False) -> float | None:
        """A numeric PARAM (an angle: degrees when larger than a turn), or None."""
        if name not in self.params:
            return None
        value, line = self.params[name]
        try:
            v = float(value)
        except ValueError:
            what = f"garbled PARAM line: {name} is {value[:24]!r}, not a number"
            if not self.skip_bad:
                raise RecordingError(p, line, what) from None
            self.bad.append(f"{p}:{line}: {what}")
            return None
        return math.radians(v) if angle and abs(v) > 2.0 * math.pi + 1e-6 else v


def _frames(
    p: Path,
    parsed: _Parsed,
    mount: tuple[float, float, float] | None,
    period: float | None,
    commands: str,
    range_max: float | None,
    max_frames: int | None,
) -> Recording:
    rows, kind, odom = parsed.rows, parsed.kind, parsed.odom
    rear = kind == "RLASER"
    side = "rear" if rear else "front"
    source: dict[str, str] = {}
    fov = parsed.param(p, f"laser_{side}_laser_fov", angle=True)
    res_deg = parsed.param(p, f"laser_{side}_laser_resolution")
    res = None if res_deg is None else math.radians(res_deg)
    max_p = parsed.param(p, f"robot_{side}_laser_max")
    offsets = [
        parsed.param(p, f"robot_{side}laser_{k}")
        for k in ("offset", "side_offset", "angular_offset")
    ]
    if fov is not None:
        source["fov"] = f"PARAM laser_{side}_laser_fov"
    if res is not None:
        source["resolution"] = f"PARAM laser_{side}_laser_resolution"
    if range_max is not None:
        rmax, source["range_max"] = range_max, "option"
    elif max_p is not None and max_p > 0.0:
        rmax, source["range_max"] = max_p, f"PARAM robot_{side}_laser_max"
    else:
        rmax, source["range_max"] = DEFAULT_RANGE_MAX, "default (a SICK LMS)"
    if mount is None:
        ahead, left, yaw = (0.0 if v is None else v for v in offsets)
        if rear:
            ahead, yaw = -ahead, yaw + math.pi
        log_mount = (ahead, left, yaw)
        given = any(v is not None for v in offsets)
        source["mount"] = f"PARAM robot_{side}laser_offset" if given else "none in the log: 0"
    else:
        log_mount = mount
        source["mount"] = "option"
    angles_cache: dict[tuple[Any, ...], NDArray[np.float64]] = {}
    raw = np.array([r.stamp for r in rows])
    digits = max(r.digits for r in rows)
    resolution = max(_resolution(r.stamp, digits) for r in rows)
    line_of = np.array([r.line for r in rows] + [t[0] for t in parsed.tail])
    full = np.concatenate([raw, [t[1] for t in parsed.tail]])
    anchor_pos: list[tuple[float, float]] = []
    if is_coarse(full, resolution):  # finely stamped lines anchor the rebuilt stamps
        fine: dict[str, bool] = {}  # many lines share one printed stamp
        for line, t, text in parsed.stamped:
            ok = fine.get(text)
            if ok is None:
                ok = fine[text] = _resolution(t, _digits(text)) <= 1e-3
            if ok:
                anchor_pos.append((float(np.searchsorted(line_of, line)), t))
    try:
        stamps, report = repair_stamps(
            full, resolution=resolution, anchors=anchor_pos, period=period
        )
        stamps = stamps[: len(rows)]
        if parsed.tail:
            report = {**report, "repaired": len(rows), "read_ahead": len(parsed.tail)}
    except ValueError as exc:
        raise RecordingError(p, None, str(exc)) from None
    poses = np.empty((len(rows), 3))
    scans: list[Scan] = []
    beams: dict[int, int] = {}
    for i, r in enumerate(rows):
        n = len(r.readings)
        if max_frames is None or i < max_frames:
            beams[n] = beams.get(n, 0) + 1
        if r.config is not None and kind == "ROBOTLASER1":
            start, _, res_r, max_r = r.config
            key: tuple[Any, ...] = ("rl", n, start, res_r)
            a = angles_cache.get(key)
            if a is None:
                a = start + res_r * np.arange(n, dtype=np.float64)
                a.setflags(write=False)
                angles_cache[key] = a
            this_max = range_max if range_max is not None else max_r
        else:
            key = (n,)
            a = angles_cache.get(key)
            if a is None:
                a = angles_cache[key] = beam_angles(n, fov, res)
            this_max = rmax
        if mount is None and r.robot_pose is not None and kind == "ROBOTLASER1":
            pose = np.asarray(r.robot_pose)
        else:
            pose, _ = axle_from_sensor(r.laser_pose, _UNIT, log_mount)
        poses[i] = pose
        scans.append(
            Scan.from_readings(
                r.readings,
                origin=r.laser_pose,
                range_min=0.0,
                range_max=this_max,
                angles=a,
                max_range_marker=this_max,
            )
        )
    moving_odom = any(tv != 0.0 or rv != 0.0 for _, tv, rv in odom) or any(
        r.velocity is not None and (r.velocity[0] != 0.0 or r.velocity[1] != 0.0) for r in rows
    )
    if commands not in ("auto", "odometry", "poses"):
        raise ValueError(f"commands: expected auto, odometry or poses, got {commands!r}")
    use_odom = commands == "odometry" or (commands == "auto" and moving_odom)
    if use_odom:
        user = _odometry_commands(rows, odom)
        what = "odometry (tv, rv)"
    else:
        user = commands_from_poses(poses, stamps)
        what = "poses (the arc from each scan to the next)"
    n_out = len(rows) if max_frames is None else min(len(rows), max_frames)
    frames = [
        Frame(
            float(stamps[i]),
            scans[i],
            (float(poses[i, 0]), float(poses[i, 1]), float(poses[i, 2])),
            user[i],
            None,
            None,
            rows[i].line,
            float(raw[i]),
        )
        for i in range(n_out)
    ]
    first = rows[0]
    laser_info: dict[str, Any] = {
        "message": kind,
        "beams": beams,
        "fov_deg": math.degrees(fov) if fov is not None else None,
        "resolution_deg": math.degrees(float(np.diff(scans[0].angles[:2])[0]))
        if len(first.readings) > 1
        else None,
        "first_angle_deg": math.degrees(float(scans[0].angles[0])) if len(first.readings) else None,
        "range_min": 0.0,
        "range_max": rmax,
        "mount": list(log_mount),
        "source": source,
    }
    robot = {k: v for k, (v, _) in parsed.params.items() if k.startswith(("robot_", "base_"))}
    return Recording(
        str(p),
        "carmen",
        frames,
        laser_info,
        report,
        what,
        parsed.bad,
        parsed.ignored,
        {"robot_params": robot, "odometry_lines": len(odom)},
    )


def _odometry_commands(
    rows: list[_Laser], odom: list[tuple[int, float, float]]
) -> list[tuple[float, float]]:
    """Per scan, the (tv, rv) of its own line (ROBOTLASER1) or of the last ODOM line before it."""
    lines = np.array([o[0] for o in odom])
    out = []
    for r in rows:
        if r.velocity is not None:
            out.append(r.velocity)
            continue
        k = int(np.searchsorted(lines, r.line)) - 1 if len(lines) else -1
        out.append((odom[k][1], odom[k][2]) if k >= 0 else (0.0, 0.0))
    return out
