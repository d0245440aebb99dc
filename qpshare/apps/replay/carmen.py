"""CARMEN logs, plain or gzip: laser lines, odometry and the laser's parameters.

The lines read (the CARMEN logger's formats)::

    FLASER n r_1 ... r_n  x y θ  odom_x odom_y odom_θ  stamp host logger_stamp
    RLASER  (the same, the rear laser)
    ROBOTLASER1 type start_angle fov resolution max_range accuracy remission_mode
                n r_1 ... r_n  m e_1 ... e_m  laser_x laser_y laser_θ  robot_x robot_y robot_θ
                tv rv forward_safety side_safety turn_axis  stamp host logger_stamp
    ODOM x y θ tv rv accel stamp host logger_stamp
    PARAM name value [stamp host logger_stamp]

``x y θ`` of a laser line is the laser's world pose, ``odom_*`` / ``robot_*`` the robot's.  An
``FLASER`` line says nothing of its laser: the field of view and resolution come from
``PARAM laser_front_laser_fov`` / ``laser_front_laser_resolution`` where the log has them, else
from the beam count (180 or 360 beams: 1° or 0.5° from −90°; 181 or 361: the same to +90°);
the maximum range from ``PARAM robot_front_laser_max``, else 80 m (a SICK LMS), and readings at
or beyond it (the SICK's 81.83 and 81.91 codes) are "nothing within range", +inf; the mounting
offset from ``PARAM robot_frontlaser_offset`` (and ``_side_offset``, ``_angular_offset``).
Other message types (``NEFF``, ``SYNC``, ``TRUEPOS``, ``RAWLASER*``...) are counted and left
out.  A line that is truncated or garbled raises :class:`~qpshare.errors.RecordingError` naming
the file and line, or with ``skip_bad`` is counted and left out.
"""

from __future__ import annotations

import gzip
import math
import re
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from qpshare.apps.replay.recording import (
    Frame,
    Recording,
    commands_from_poses,
    is_coarse,
    repair_stamps,
)
from qpshare.control.chair import ChairParams, axle_from_sensor
from qpshare.control.scan import Scan
from qpshare.errors import RecordingError

__all__ = ["DEFAULT_RANGE_MAX", "beam_angles", "read_carmen"]

DEFAULT_RANGE_MAX = 80.0
"""Maximum range of a laser line whose log does not give one [m]: a SICK LMS at cm resolution
(its "no return" codes, 81.83 to 81.91, lie beyond it)."""

_TYPE = re.compile(r"[A-Z][A-Z0-9_]*\Z")
_LASERS = ("ROBOTLASER1", "FLASER", "RLASER")
_UNIT = ChairParams()


class _BadLineError(Exception):
    """A line that cannot be read; the reader adds the file and line."""


def _float(token: str, what: str) -> float:
    try:
        return float(token)
    except ValueError:
        raise _BadLineError(f"garbled line: {what} is {token[:24]!r}, not a number") from None


def _digits(token: str) -> int:
    """Significant digits of a printed number: ``32.9068`` and ``1.13486e+09`` have 6."""
    mantissa = token.lower().partition("e")[0].lstrip("+-").replace(".", "").lstrip("0")
    return max(len(mantissa), 1)


def _resolution(value: float, digits: int) -> float:
    """The resolution of a number printed to ``digits`` significant digits."""
    if value == 0.0 or not math.isfinite(value):
        return 0.0
    return 10.0 ** (math.floor(math.log10(abs(value))) - digits + 1)


def beam_angles(
    n: int, fov: float | None = None, resolution: float | None = None
) -> NDArray[np.float64]:
    """Beam angles of a laser line relative to the laser's heading [rad].

    Args:
        n: Number of beams.
        fov: Field of view [rad]; the first beam is at −fov/2.  Without it, −π/2.
        resolution: Angle between beams [rad]; without it, π/(n − 1) for an odd count (181,
            361: −90° to +90°) and π/n for an even one (180, 360: −90° to +89° or +89.5°).

    Returns:
        The angles (n,), read-only.
    """
    if resolution is None:
        resolution = math.pi / (n - 1) if n % 2 == 1 and n > 1 else math.pi / max(n, 1)
    start = -0.5 * (math.pi if fov is None else fov)
    out = start + resolution * np.arange(n, dtype=np.float64)
    out.setflags(write=False)
    return out


@dataclass
class _Laser:
    """One laser line, parsed."""

    line: int
    kind: str
    readings: NDArray[np.float64]
    laser_pose: tuple[float, float, float]
    robot_pose: tuple[float, float, float] | None
    stamp: float
    digits: int
    velocity: tuple[float, float] | None = None
    config: tuple[float, float, float, float] | None = None  # start, fov, resolution, max


def _lines(path: Path) -> Iterator[tuple[int, str]]:
    with path.open("rb") as f:
        gz = f.read(2) == b"\x1f\x8b"
    opener = gzip.open if gz else open
    n = 0
    with opener(path, "rt", encoding="utf-8", errors="replace") as f:
        try:
            for n, line in enumerate(f, start=1):
                yield n, line
        except (EOFError, OSError, zlib.error) as exc:
            raise RecordingError(
                path, n + 1, f"the compressed file ends early or is corrupt ({exc})"
            ) from None


def _param_angle(value: str) -> float:
    """A CARMEN angle parameter: degrees when larger than a turn, else radians."""
    v = float(value)
    return math.radians(v) if abs(v) > 2.0 * math.pi + 1e-6 else v


def _parse_laser(kind: str, tokens: list[str], line: int) -> _Laser:
    if kind == "ROBOTLASER1":
        if len(tokens) < 10:
            raise _BadLineError(f"truncated {kind} line: {len(tokens)} fields")
        start, fov, res, rmax = (
            _float(tokens[k], name)
            for k, name in ((2, "start_angle"), (3, "fov"), (4, "resolution"), (5, "max range"))
        )
        n = _count(tokens[8])
        k = 9 + n
        if len(tokens) <= k:
            raise _BadLineError(
                f"truncated {kind} line: {len(tokens)} fields, {n} readings announced"
            )
        m = _count(tokens[k])
        k += 1 + m
        need = k + 12
        if len(tokens) < need:
            raise _BadLineError(f"truncated {kind} line: {len(tokens)} of {need} fields")
        readings = _readings(tokens[9 : 9 + n], kind)
        vals = [_float(tokens[k + i], f"field {k + i + 1}") for i in range(12)]
        _check_after(tokens, k + 12, kind, n)
        return _Laser(
            line,
            kind,
            readings,
            _pose(vals[0:3]),
            _pose(vals[3:6]),
            vals[11],
            _digits(tokens[k + 11]),
            (vals[6], vals[7]),
            (start, fov, res, rmax),
        )
    if len(tokens) < 2:
        raise _BadLineError(f"truncated {kind} line: no beam count")
    n = _count(tokens[1])
    need = 2 + n + 7
    if len(tokens) < need:
        raise _BadLineError(f"truncated {kind} line: {len(tokens)} of {need} fields ({n} readings)")
    readings = _readings(tokens[2 : 2 + n], kind)
    k = 2 + n
    vals = [_float(tokens[k + i], f"field {k + i + 1}") for i in range(7)]
    _check_after(tokens, k + 7, kind, n)
    return _Laser(
        line,
        kind,
        readings,
        _pose(vals[0:3]),
        _pose(vals[3:6]),
        vals[6],
        _digits(tokens[k + 6]),
    )


def _count(token: str) -> int:
    try:
        n = int(token)
    except ValueError:
        raise _BadLineError(f"garbled line: the beam count is {token[:24]!r}") from None
    if n < 0 or n > 100_000:
        raise _BadLineError(f"garbled line: a beam count of {n}")
    return n


def _readings(tokens: list[str], kind: str) -> NDArray[np.float64]:
    try:
        return np.array(list(map(float, tokens)), dtype=np.float64)
    except ValueError:
        bad = next(t for t in tokens if not _is_number(t))
        raise _BadLineError(f"garbled {kind} line: reading {bad[:24]!r} is not a number") from None


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _check_after(tokens: list[str], k: int, kind: str, n: int) -> None:
    """The field after the stamp is the host name: a number there means a wrong beam count."""
    if len(tokens) > k and _is_number(tokens[k]):
        raise _BadLineError(f"garbled {kind} line: {n} readings announced, but more numbers follow")


def _pose(vals: list[float]) -> tuple[float, float, float]:
    if not all(math.isfinite(v) for v in vals):
        raise _BadLineError("garbled line: a pose that is not finite")
    return (vals[0], vals[1], vals[2])


def read_carmen(
    path: str | Path,
    *,
    laser: Literal["auto", "front", "rear", "FLASER", "RLASER", "ROBOTLASER1"] = "auto",
    skip_bad: bool = False,
    mount: tuple[float, float, float] | None = None,
    period: float | None = None,
    commands: Literal["auto", "odometry", "poses"] = "auto",
    max_frames: int | None = None,
    range_max: float | None = None,
) -> Recording:
    """Read a CARMEN log into frames (see the module docstring for the lines read).

    Args:
        path: The log, plain or gzip.
        laser: Which laser lines become frames: ``auto`` takes ``ROBOTLASER1``, else
            ``FLASER``, else ``RLASER``; ``front`` is FLASER or ROBOTLASER1, ``rear`` RLASER.
        skip_bad: Leave out truncated or garbled lines, counting them, instead of raising.
        mount: The laser's pose on the robot (ahead [m], left [m], yaw [rad]), overriding the
            log's ``PARAM robot_frontlaser_offset`` (or rear) lines.
        period: Seconds between scans, overriding the stamps.
        commands: Where the user's commands come from: the odometry's (tv, rv) when the log
            records them (``auto`` checks that some are non-zero), else the arc from each
            scan's pose to the next one's.
        max_frames: Read only the first this many scans.
        range_max: Maximum range [m], overriding the log.

    Returns:
        The recording.

    Raises:
        RecordingError: The file cannot be read, a line is truncated or garbled (without
            ``skip_bad``), or there is no laser line.
    """
    p = Path(path)
    if not p.is_file():
        raise RecordingError(p, None, "no such file")
    bad: list[str] = []
    ignored: dict[str, int] = {}
    params: dict[str, tuple[str, int]] = {}
    lasers: dict[str, list[_Laser]] = {k: [] for k in _LASERS}
    odom: list[tuple[int, float, float]] = []  # line, tv, rv
    stamped: list[tuple[int, float, str]] = []  # line, stamp, as printed: ODOM and PARAM
    wanted = {"auto": ("ROBOTLASER1", "FLASER"), "front": ("ROBOTLASER1", "FLASER")}.get(
        laser, ("RLASER",) if laser == "rear" else (laser,)
    )
    if laser not in ("auto", "front", "rear", *_LASERS):
        raise ValueError(f"laser: expected auto, front, rear or one of {_LASERS}, got {laser!r}")
    limit = None if max_frames is None else max_frames + 1
    cut = False
    lines = _lines(p)
    while True:
        try:
            lineno, text = next(lines)
        except StopIteration:
            break
        except RecordingError as exc:
            if not skip_bad:
                raise
            bad.append(str(exc))
            break
        tokens = text.split()
        if not tokens or tokens[0].startswith("#"):
            continue
        kind = tokens[0]
        try:
            if kind in lasers:
                lasers[kind].append(_parse_laser(kind, tokens, lineno))
                if limit is not None and any(len(lasers[k]) >= limit for k in wanted):
                    cut = True
                    break
            elif kind == "ODOM":
                if len(tokens) < 8:
                    raise _BadLineError(f"truncated ODOM line: {len(tokens)} of 10 fields")
                try:
                    vals = list(map(float, tokens[1:8]))
                except ValueError:
                    vals = [_float(tokens[i], f"ODOM field {i + 1}") for i in range(1, 8)]
                if not (
                    math.isfinite(vals[0]) and math.isfinite(vals[1]) and math.isfinite(vals[2])
                ):
                    raise _BadLineError("garbled ODOM line: a pose that is not finite")
                odom.append((lineno, vals[3], vals[4]))
                if vals[6] > 0.0:
                    stamped.append((lineno, vals[6], tokens[7]))
            elif kind == "PARAM":
                if len(tokens) < 3:
                    raise _BadLineError(f"truncated PARAM line: {len(tokens)} fields")
                params[tokens[1]] = (tokens[2], lineno)
                if len(tokens) > 3 and _is_number(tokens[3]):
                    stamp = float(tokens[3])
                    if stamp > 0.0:
                        stamped.append((lineno, stamp, tokens[3]))
            elif _TYPE.match(kind):
                ignored[kind] = ignored.get(kind, 0) + 1
            else:
                raise _BadLineError(f"garbled line: {kind[:24]!r} is no message type")
        except _BadLineError as exc:
            if not skip_bad:
                raise RecordingError(p, lineno, str(exc)) from None
            bad.append(f"{p}:{lineno}: {exc}")
    chosen = next((k for k in wanted if lasers[k]), None)
    if chosen is None:
        raise RecordingError(p, None, f"no {' or '.join(wanted)} line in the log")
    for other in _LASERS:
        if other != chosen and lasers[other]:
            ignored[other] = len(lasers[other])
    rows = lasers[chosen]
    tail: list[tuple[int, float, int]] = []
    digits = max(r.digits for r in rows)
    resolution = max(_resolution(r.stamp, digits) for r in rows)
    if cut and period is None and is_coarse([r.stamp for r in rows], resolution):
        tail = _tail_stamps(lines, chosen, stamped)
    parsed = _Parsed(rows, chosen, params, odom, stamped, bad, ignored, skip_bad, tail)
    return _frames(p, parsed, mount, period, commands, range_max, max_frames)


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
