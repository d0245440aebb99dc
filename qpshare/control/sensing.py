"""The one place that reads range scans: returns, unknown sectors, and the health of each sensor.

Every coordinator sees scans only through what :func:`read_scans` makes of them (by way of
:func:`~qpshare.control.builder.build_tick`), so the paper's heuristic and the QP read a sensor the
same way.  For each scan, with the REP 117 meanings of :mod:`qpshare.control.scan`:

- **Stale**: a scan whose stamp is further than ``scan_timeout`` from the tick's time (or not a
  number) is stale; the tick is a fault (``scan_stale``) and the chair stops.
- **Failed**: a scan with no beams, a non-finite origin (the pose estimate failed), or more
  than ``max_invalid`` of its beams invalid has failed (``scan_failed``); so has a long-range
  scan that sees nothing at all in any beam (``scan_blank``: indoors a scanner of range
  ``blank_range`` or more always sees some wall, so a sweep of nothing but ``+inf`` is taken
  as a dead sensor, not as open space).  Both stop the chair.
- **Unknown sectors**: a run of consecutive invalid beams is space the sensor cannot see now.
  When an object of ``min_object`` could hide in it within ``reach`` of the chair's disc, the
  directions from q into that sector become rows ``n·u <= 0``: the chair does not move its
  body toward what it cannot see (``unknown_space``).  Narrower gaps are closed by the beams
  either side of them (``beams_invalid`` still reports them).
- **Returns**: finite in-range readings and ``-inf`` readings (placed at range_min,
  ``beams_too_close``) are obstacle points.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from qpshare.control.scan import Scan, beam_range
from qpshare.errors import InputError

__all__ = [
    "FAULT_FLAGS",
    "SCAN_TIMEOUT",
    "STICK_TIMEOUT",
    "Sensed",
    "SensorPolicy",
    "read_scans",
]

STICK_TIMEOUT = 0.5
"""A stick reading older than this is stale [s] (twist_mux drops an input after 0.5 s)."""
SCAN_TIMEOUT = 0.3
"""A scan older than this is stale [s]: a few periods of a 10 to 40 Hz laser."""

FAULT_FLAGS = frozenset(
    {
        "pose_invalid",
        "odometry_invalid",
        "stick_stale",
        "scan_stale",
        "scan_failed",
        "scan_blank",
    }
)
"""Flags of a tick that stop the chair with :attr:`~qpshare.control.tick.Mode.FAULT`."""


@dataclass(frozen=True)
class SensorPolicy:
    """Timeouts and thresholds of the tick builder's sensor checks (module docstring).

    Attributes:
        stick_timeout: A stick reading older than this is stale [s].
        scan_timeout: A scan older than this is stale [s].
        max_invalid: A scan with more than this fraction of invalid beams has failed.
        min_object: The smallest object the chair must not drive into unseen [m]: an unknown
            sector narrower than this within reach is ignored.
        reach: Distance beyond the chair's disc within which unknown space counts [m] (the
            coordinators' default activation distance δ).
        blank_range: A scan of at least this range_max that sees nothing in any beam has failed
            [m]; ``inf`` turns the check off (a chair in the open).
    """

    stick_timeout: float = STICK_TIMEOUT
    scan_timeout: float = SCAN_TIMEOUT
    max_invalid: float = 0.5
    min_object: float = 0.05
    reach: float = 0.5
    blank_range: float = 4.0

    def __post_init__(self) -> None:
        for name in ("stick_timeout", "scan_timeout", "min_object", "reach", "blank_range"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0.0:
                raise InputError(f"SensorPolicy.{name}: expected a positive number, got {value!r}")
        if not 0.0 <= self.max_invalid < 1.0:
            raise InputError(
                f"SensorPolicy.max_invalid: expected a fraction in [0, 1), got {self.max_invalid!r}"
            )


DEFAULT_POLICY = SensorPolicy()


@dataclass(frozen=True)
class Sensed:
    """What the scans of one tick show.

    Attributes:
        points: Obstacle points (k, 2) [m] (empty when not asked for).
        unknown: Unit normals (m, 2) of the unknown-space rows ``n·u <= 0``.
        flags: What was found (module docstring).
    """

    points: NDArray[np.float64]
    unknown: NDArray[np.float64]
    flags: tuple[str, ...]


_NONE = np.zeros((0, 2))
_NONE.setflags(write=False)
# status codes of _read_scan
_OK, _FAILED, _BLANK = 0, 1, 2


def read_scans(
    scans: Sequence[Scan],
    qx: float,
    qy: float,
    radius: float,
    time: float,
    policy: SensorPolicy = DEFAULT_POLICY,
    want_points: bool = True,
) -> Sensed:
    """Read the scans of one tick (module docstring).

    Args:
        scans: The scans.
        qx: Controlled point x [m] (finite).
        qy: Controlled point y [m] (finite).
        radius: The chair's disc radius [m].
        time: The tick's time [s].
        policy: Timeouts and thresholds.
        want_points: Whether to return the obstacle points (False when the caller already has
            them, e.g. from a memory fed with these scans).

    Returns:
        Points, unknown-space normals and flags.
    """
    flags: list[str] = []
    points: list[NDArray[np.float64]] = []
    normals: list[NDArray[np.float64]] = []
    for scan in scans:
        if not abs(time - scan.stamp) <= policy.scan_timeout:
            if "scan_stale" not in flags:
                flags.append("scan_stale")
            continue
        x, y, heading = scan.origin
        if not (math.isfinite(x - qx) and math.isfinite(y - qy) and math.isfinite(heading)):
            if "scan_failed" not in flags:
                flags.append("scan_failed")
            continue
        pts, unknown, status, n_invalid, n_close = _read_scan(
            scan.ranges,
            scan.angles,
            x,
            y,
            heading,
            scan.range_min,
            scan.range_max,
            qx,
            qy,
            radius,
            radius + policy.reach,
            policy.min_object,
            policy.max_invalid,
            scan.range_max >= policy.blank_range,
            want_points,
        )
        if status != _OK:
            word = "scan_failed" if status == _FAILED else "scan_blank"
            if word not in flags:
                flags.append(word)
            continue
        if n_invalid and "beams_invalid" not in flags:
            flags.append("beams_invalid")
        if n_close and "beams_too_close" not in flags:
            flags.append("beams_too_close")
        if len(pts):
            points.append(pts)
        if len(unknown):
            normals.append(unknown)
    if normals:
        flags.append("unknown_space")
    return Sensed(
        _join(points),
        _join(normals),
        tuple(flags),
    )


def _join(parts: list[NDArray[np.float64]]) -> NDArray[np.float64]:
    if not parts:
        return _NONE
    if len(parts) == 1:
        return parts[0]
    return np.concatenate(parts)


@njit(cache=True)
def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def _exit(ox: float, oy: float, ex: float, ey: float, c: float) -> float:
    """Smallest t >= 0 at which o + t e (|e| = 1, o relative to q) is at distance c from q."""
    b = ex * ox + ey * oy
    oo = ox * ox + oy * oy - c * c
    if oo >= 0.0:
        return 0.0
    return -b + math.sqrt(b * b - oo)


@njit(cache=True)
def _sector_normals(
    out: NDArray[np.float64],
    k: int,
    sx: float,
    sy: float,
    lo: float,
    width: float,
    radius: float,
    far: float,
) -> int:
    """Append to out[k:] the normals of the directions from q (the origin) into a sector.

    The sector is the wedge from the sensor at (sx, sy) (relative to q) between the world angles
    lo and lo + width (width < π), between the chair's disc and the reach circle ``far``.  Its
    directions from q form an arc whose ends are among those of the points where the wedge's
    edges (and, for safety, its bisector) cross the two circles; the arc's two end directions
    are its rows.  An arc of π or more forbids every direction (three rows: u = 0).
    """
    dist = math.hypot(sx, sy)
    if dist >= far:
        # a sensor beyond reach (not on the chair): forbid every direction when the sector can
        # reach the disc at all
        half = math.asin(min(1.0, far / dist))
        centre = math.atan2(-sy, -sx)
        gap = abs(_wrap(centre - (lo + 0.5 * width)))
        if gap > half + 0.5 * width:
            return k
        for j in range(3):
            a = centre + j * (2.0 * math.pi / 3.0)
            out[k, 0], out[k, 1] = math.cos(a), math.sin(a)
            k += 1
        return k
    px = np.empty(6)
    py = np.empty(6)
    n = 0
    for f in (0.0, 0.5, 1.0):
        a = lo + f * width
        ex, ey = math.cos(a), math.sin(a)
        t_near = _exit(sx, sy, ex, ey, radius)
        t_far = _exit(sx, sy, ex, ey, far)
        px[n], py[n] = sx + t_near * ex, sy + t_near * ey
        px[n + 1], py[n + 1] = sx + t_far * ex, sy + t_far * ey
        n += 2
    # reference: the bisector's far point, inside the sector
    rx, ry = px[3], py[3]
    rn = math.hypot(rx, ry)
    rx, ry = rx / rn, ry / rn
    lo_phi = 0.0
    hi_phi = 0.0
    for i in range(n):
        d = math.hypot(px[i], py[i])
        if d == 0.0:
            continue
        phi = math.atan2(rx * py[i] - ry * px[i], rx * px[i] + ry * py[i])
        lo_phi = min(lo_phi, phi)
        hi_phi = max(hi_phi, phi)
    base = math.atan2(ry, rx)
    if hi_phi - lo_phi >= math.pi - 1e-9:
        for j in range(3):
            a = base + j * (2.0 * math.pi / 3.0)
            out[k, 0], out[k, 1] = math.cos(a), math.sin(a)
            k += 1
        return k
    for phi in (lo_phi, hi_phi):
        out[k, 0], out[k, 1] = math.cos(base + phi), math.sin(base + phi)
        k += 1
    return k


@njit(cache=True)
def _read_scan(
    ranges: NDArray[np.float64],
    angles: NDArray[np.float64],
    x: float,
    y: float,
    heading: float,
    range_min: float,
    range_max: float,
    qx: float,
    qy: float,
    radius: float,
    far: float,
    min_object: float,
    max_invalid: float,
    check_blank: bool,
    want_points: bool,
) -> tuple[NDArray[np.float64], NDArray[np.float64], int, int, int]:
    """Points, unknown normals, status, invalid count and too-close count of one scan."""
    n = ranges.shape[0]
    pts = np.empty((n if want_points else 0, 2))
    k = 0
    n_invalid = 0
    n_close = 0
    n_seen = 0
    for i in range(n):
        r = beam_range(ranges[i], range_min, range_max)
        if ranges[i] == -np.inf:
            n_close += 1
        elif r == np.inf:
            continue
        elif math.isnan(r):
            n_invalid += 1
            continue
        n_seen += 1
        if want_points:
            a = angles[i] + heading
            pts[k, 0] = x + r * math.cos(a)
            pts[k, 1] = y + r * math.sin(a)
            k += 1
    none = np.zeros((0, 2))
    if n == 0 or n_invalid > max_invalid * n:
        return none, none, _FAILED, n_invalid, n_close
    if check_blank and n_seen == 0 and n_close == 0:
        return none, none, _BLANK, n_invalid, n_close
    if n_invalid == 0:
        return pts[:k].copy(), none, _OK, 0, n_close
    # unknown sectors: runs of consecutive invalid beams
    sx, sy = x - qx, y - qy
    reach = math.hypot(sx, sy) + far
    normals = np.empty((3 * n, 2))
    m = 0
    i = 0
    while i < n:
        if not math.isnan(beam_range(ranges[i], range_min, range_max)):
            i += 1
            continue
        j = i
        while j + 1 < n and math.isnan(beam_range(ranges[j + 1], range_min, range_max)):
            j += 1
        # the run i..j, each end widened by half the spacing to its outer neighbour
        span = 0.0
        for b in range(i, j):
            span += _wrap(angles[b + 1] - angles[b])
        before = after = 0.0
        if n > 1:
            ib = i if i > 0 else 1
            ia = j + 1 if j + 1 < n else n - 1
            before = _wrap(angles[ib] - angles[ib - 1])
            after = _wrap(angles[ia] - angles[ia - 1])
        start = -0.5 * before
        end = span + 0.5 * after
        lo = min(start, end)
        width = abs(end - start)
        if width * reach >= min_object:
            if width >= math.pi:
                base = heading + angles[i]
                for t in range(3):
                    a = base + t * (2.0 * math.pi / 3.0)
                    normals[m, 0], normals[m, 1] = math.cos(a), math.sin(a)
                    m += 1
            else:
                m = _sector_normals(
                    normals, m, sx, sy, heading + angles[i] + lo, width, radius, far
                )
        i = j + 1
    return pts[:k].copy(), normals[:m].copy(), _OK, n_invalid, n_close
