"""What every reader hands over: a recording as a list of frames, one per laser scan.

A :class:`Frame` holds one scan already in REP 117 (through
:meth:`~qpshare.control.scan.Scan.from_readings`), the axle's world pose at that scan, the
user's command and, where the recording has it, the robot's measured velocity.  The readers
(:mod:`.carmen`, :mod:`.rosbag`) build them; :func:`read_recording` picks the reader from the
file.  The stamp repair and the commands recovered from poses, which both readers need, live
here too.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from qpshare.control.scan import Scan

__all__ = [
    "Frame",
    "Recording",
    "arc_command",
    "commands_from_poses",
    "is_coarse",
    "repair_stamps",
]


@dataclass(frozen=True)
class Frame:
    """One laser scan of a recording, with what the robot did and was asked to do then.

    Attributes:
        stamp: Time of the scan [s], repaired to increase strictly (see :func:`repair_stamps`).
        scan: The scan in REP 117; its origin is the laser's world pose.
        pose: The axle's world pose (x [m], y [m], θ [rad]).
        user: The user's command (v [m/s], ω [rad/s]), or None when there is none.
        stick: A joystick deflection (forward, left) in [-1, 1]² instead of ``user`` (a ROS
            ``Joy`` topic), or None.
        velocity: The robot's measured (v, ω) at the scan, where the recording has it
            (odometry); None otherwise.
        line: Line of the scan in a log, or number of its message in a bag (from 1).
        raw_stamp: The stamp as recorded [s].
    """

    stamp: float
    scan: Scan
    pose: tuple[float, float, float]
    user: tuple[float, float] | None = None
    stick: tuple[float, float] | None = None
    velocity: tuple[float, float] | None = None
    line: int = 0
    raw_stamp: float = math.nan


@dataclass
class Recording:
    """A recording read into frames.

    Attributes:
        path: The file or bag folder it was read from.
        kind: "carmen", "ros1" or "ros2".
        frames: One frame per laser scan, in order.
        laser: What is known of the laser: beams, fov, resolution, range_min, range_max,
            the mount (ahead [m], left [m], yaw [rad]) and where each came from.
        stamps: How the stamps were repaired: ``regime`` ("as recorded", "repaired" or
            "rebuilt"), ``backwards`` (steps back in time), ``repaired`` (frames whose stamp
            was replaced), ``period`` (median seconds between frames).
        commands: Where the user's commands come from (e.g. "poses", "/cmd_vel (Twist)").
        bad: Lines or messages skipped as bad (``skip_bad``), each "file:line: what".
        ignored: Per message type the reader does not use, how many there were.
        meta: Anything else the reader found (topics, robot parameters of the log).
    """

    path: str
    kind: str
    frames: list[Frame]
    laser: dict[str, Any] = field(default_factory=dict)
    stamps: dict[str, Any] = field(default_factory=dict)
    commands: str = ""
    bad: list[str] = field(default_factory=list)
    ignored: dict[str, int] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.frames)

    def head(self, n: int) -> Recording:
        """The same recording cut to its first n frames."""
        return Recording(
            self.path,
            self.kind,
            self.frames[:n],
            dict(self.laser),
            dict(self.stamps),
            self.commands,
            list(self.bad),
            dict(self.ignored),
            dict(self.meta),
        )


def _longest_increasing(values: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Mask of one longest strictly increasing subsequence (patience sorting, O(n log n))."""
    n = len(values)
    tails: list[float] = []
    tail_idx: list[int] = []
    prev = np.full(n, -1)
    for i, v in enumerate(values):
        lo, hi = 0, len(tails)
        while lo < hi:
            mid = (lo + hi) // 2
            if tails[mid] < v:
                lo = mid + 1
            else:
                hi = mid
        if lo == len(tails):
            tails.append(v)
            tail_idx.append(i)
        else:
            tails[lo] = v
            tail_idx[lo] = i
        prev[i] = tail_idx[lo - 1] if lo > 0 else -1
    keep = np.zeros(n, dtype=bool)
    k = tail_idx[-1] if tail_idx else -1
    while k >= 0:
        keep[k] = True
        k = prev[k]
    return keep


def _interpolate(
    n: int, index: NDArray[np.float64], times: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Times of frames 0..n-1 by linear interpolation between two or more anchors.

    Beyond the anchors the nearest anchored segment's rate continues.
    """
    k = np.arange(n, dtype=np.float64)
    out: NDArray[np.float64] = np.interp(k, index, times)
    lo_rate = (times[1] - times[0]) / (index[1] - index[0])
    hi_rate = (times[-1] - times[-2]) / (index[-1] - index[-2])
    out = np.where(k < index[0], times[0] + (k - index[0]) * lo_rate, out)
    out = np.where(k > index[-1], times[-1] + (k - index[-1]) * hi_rate, out)
    return out


def is_coarse(
    raw: Sequence[float] | NDArray[np.float64], resolution: float, coarse: float = 0.05
) -> bool:
    """Whether stamps are too coarse to time the frames.

    They are when printed to more than ``coarse`` seconds and most frames share their stamp
    with the one before.
    """
    t = np.asarray(raw, dtype=np.float64).reshape(-1)
    if resolution <= coarse or len(t) < 2:
        return False
    return bool(np.mean(np.diff(t) == 0.0) > 0.5)


def repair_stamps(
    raw: Sequence[float] | NDArray[np.float64],
    *,
    resolution: float = 0.0,
    anchors: Sequence[tuple[float, float]] = (),
    period: float | None = None,
    coarse: float = 0.05,
    min_step: float = 0.25,
) -> tuple[NDArray[np.float64], dict[str, Any]]:
    """Strictly increasing stamps for frames whose recorded stamps may step back or repeat.

    The order of the frames is trusted, their stamps are not.  Of stamps fine enough to time
    the frames, the longest run of frames whose stamps advance by at least ``min_step`` times the
    median step per frame is kept, and every other frame's stamp is interpolated between its
    kept neighbours: one stamp out of order changes one frame, and so does a burst of frames
    stamped a few milliseconds apart after the logger stalled (the intel log has them: scans
    0.01 s apart whose poses differ by 30°).

    Stamps printed with too few digits (``1.13486e+09`` is a stamp to 10⁴ s), so that most
    frames share their stamp with the one before, are rebuilt instead (:func:`is_coarse`):
    each frame where the printed value changes has crossed a rounding boundary, which
    anchors it in time, as does any finely stamped line of the file (``anchors``); frames in
    between are interpolated, frames beyond extrapolated at the rate of the nearest anchored
    span.  A given ``period`` replaces all that: frame k is at ``raw[0] + k period``.

    Args:
        raw: Recorded stamps of the frames in order [s].
        resolution: The coarsest resolution among the recorded stamps [s] (0: exact).
        anchors: (frame position, time) of finely stamped lines that are not frames; a
            position is the number of frames before the line.
        period: Seconds between frames, overriding the stamps.
        coarse: Resolution above which repeated stamps are rebuilt rather than repaired [s].
        min_step: The smallest step per frame a kept stamp makes, as a fraction of the median.

    Returns:
        The stamps, and a report: ``regime``, ``backwards``, ``repaired``, ``period``.

    Raises:
        ValueError: The stamps are too coarse and nothing else tells the time (give
            ``period``).
    """
    t = np.asarray(raw, dtype=np.float64).reshape(-1)
    n = t.shape[0]
    backwards = int(np.sum(np.diff(t) < 0.0)) if n > 1 else 0
    report: dict[str, Any] = {"backwards": backwards}
    if n == 0:
        return t.copy(), {**report, "regime": "as recorded", "repaired": 0, "period": None}
    if period is not None:
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f"period: expected a positive number of seconds, got {period}")
        start = t[0] if math.isfinite(t[0]) else 0.0
        out = start + period * np.arange(n, dtype=np.float64)
        return out, {**report, "regime": "period", "repaired": n, "period": float(period)}
    if is_coarse(t, resolution, coarse):
        idx: list[float] = []
        times: list[float] = []
        for i in range(1, n):
            if t[i] > t[i - 1]:
                idx.append(float(i))
                times.append(float(t[i] - 0.5 * resolution))
        for pos, time in anchors:
            idx.append(float(pos))
            times.append(float(time))
        order = np.argsort(idx, kind="stable")
        index = np.asarray(idx)[order]
        when = np.asarray(times)[order]
        keep = _longest_increasing(when) if len(when) else np.zeros(0, dtype=bool)
        index, when = index[keep], when[keep]
        # several anchors at one position: keep the last
        if len(index):
            last = np.append(index[1:] != index[:-1], True)
            index, when = index[last], when[last]
        if len(index) < 2:
            raise ValueError(
                f"the stamps are printed to {resolution:g} s and nothing else in the recording "
                "tells the time between scans: give the period (seconds between scans)"
            )
        out = _interpolate(n, index, when)
        rate = float(np.median(np.diff(out))) if n > 1 else None
        return out, {**report, "regime": "rebuilt", "repaired": n, "period": rate}
    finite = np.isfinite(t)
    steps = np.diff(t[finite])
    steps = steps[steps > 0.0]
    slow = min_step * float(np.median(steps)) if len(steps) else 0.0
    keep = np.zeros(n, dtype=bool)
    k = np.flatnonzero(finite).astype(np.float64)
    keep[finite] = _longest_increasing(t[finite] - slow * k)
    repaired = int(n - keep.sum())
    if keep.sum() == 0:
        raise ValueError(
            "no finite stamp in the recording: give the period (seconds between scans)"
        )
    index = np.flatnonzero(keep).astype(np.float64)
    if n == 1:
        return t.copy(), {**report, "regime": "as recorded", "repaired": 0, "period": None}
    if len(index) == 1:
        raise ValueError("every scan has the same stamp: give the period (seconds between scans)")
    out = _interpolate(n, index, t[keep])
    rate = float(np.median(np.diff(out))) if n > 1 else None
    regime = "repaired" if repaired else "as recorded"
    return out, {**report, "regime": regime, "repaired": repaired, "period": rate}


def arc_command(
    a: Sequence[float] | NDArray[np.float64], b: Sequence[float] | NDArray[np.float64], dt: float
) -> tuple[float, float]:
    """The constant (v, ω) of a unicycle that goes from pose a to pose b in dt, as an arc.

    An arc turning by Δθ at speed v has a chord of length ``2 v/ω sin(Δθ/2)`` pointing along
    ``θ_a + Δθ/2``; v is negative when the chord points backwards.  Sideways motion, which a
    unicycle cannot make (pose noise, a slipping wheel), is left out.

    Args:
        a: Axle pose (x, y, θ) at the start.
        b: Axle pose at the end.
        dt: Time between them [s], positive.

    Returns:
        (v [m/s], ω [rad/s]).
    """
    dth = math.atan2(math.sin(b[2] - a[2]), math.cos(b[2] - a[2]))
    dx, dy = b[0] - a[0], b[1] - a[1]
    mid = a[2] + 0.5 * dth
    along = dx * math.cos(mid) + dy * math.sin(mid)
    half = 0.5 * dth
    scale = half / math.sin(half) if abs(half) > 1e-9 else 1.0
    return along * scale / dt, dth / dt


def commands_from_poses(
    poses: NDArray[np.float64], stamps: NDArray[np.float64]
) -> list[tuple[float, float]]:
    """The user's command at each frame recovered from the poses: the arc to the next frame.

    What the robot did between two scans is what it was asked to do then (a recording without
    commands, such as the corrected CARMEN logs, has nothing closer).  The last frame repeats
    the command before it.

    Args:
        poses: Axle poses (n, 3).
        stamps: Strictly increasing stamps (n,) [s].

    Returns:
        One (v, ω) per frame.
    """
    n = len(poses)
    if n == 0:
        return []
    if n == 1:
        return [(0.0, 0.0)]
    out = [arc_command(poses[k], poses[k + 1], stamps[k + 1] - stamps[k]) for k in range(n - 1)]
    out.append(out[-1])
    return out
