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

import math
from pathlib import Path
from typing import Literal

from qpshare.apps.replay._carmen_frames import _frames, _Parsed, _tail_stamps
from qpshare.apps.replay._carmen_lines import (
    _LASERS,
    _TYPE,
    DEFAULT_RANGE_MAX,
    _BadLineError,
    _float,
    _is_number,
    _Laser,
    _lines,
    _parse_laser,
    _resolution,
    beam_angles,
)
from qpshare.apps.replay.recording import (
    Recording,
    is_coarse,
)
from qpshare.errors import RecordingError

__all__ = ["DEFAULT_RANGE_MAX", "beam_angles", "read_carmen"]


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
