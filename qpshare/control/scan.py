"""What a range sensor hands over: one sweep as REP 117 ranges, in the world frame.

This is the type a real laser driver's message becomes before the control layer uses it (the
simulated sensors in :mod:`qpshare.sim.sensors` produce it too).  Ranges follow REP 117 exactly:

==============================  ===============================================================
range                           meaning
==============================  ===============================================================
finite, in [range_min,          a return: an obstacle at that range
range_max)
``+inf``                        no return within range: the beam saw free space to range_max
``-inf``                        an object closer than range_min (placed at range_min)
``nan``                         an invalid reading (a dropout): unknown, not free
any other finite value          invalid too (sensor_msgs/LaserScan: values outside
                                [range_min, range_max] are to be discarded); a reading of
                                exactly range_max is what a saturated or stuck driver sends
==============================  ===============================================================

A driver's raw readings become REP 117 through :meth:`Scan.from_readings`, so a "no
return" reading of 0.0 is never an obstacle inside the chair.  How the control layer reads a
scan (returns, unknown sectors, failed or stale sensors) is
:mod:`qpshare.control.sensing`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from qpshare.control.inputs import real
from qpshare.errors import InputError

__all__ = ["Scan"]


def _beams(value: object, name: str) -> NDArray[np.float64]:
    if type(value) is np.ndarray and value.dtype == np.float64 and value.ndim == 1:
        return value
    try:
        out = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: expected an array of numbers ({exc})") from None
    if out.ndim != 1:
        raise InputError(f"{name}: expected a 1-D array, got shape {out.shape}")
    return out


@dataclass(frozen=True)
class Scan:
    """One sweep of a range sensor.

    Construction checks what a programmer controls and raises
    :class:`~qpshare.errors.InputError` naming the field: the arrays' shapes, finite angles, and
    ``0 <= range_min < range_max``.  What a sensor or an estimator controls is not checked here
    (NaN ranges, a non-finite origin or stamp): the tick builder reads those as faults.

    Attributes:
        angles: Beam angles relative to the sensor's heading (n,) [rad], in scan order.
        ranges: Ranges (n,) [m], with the REP 117 values ``+inf``, ``-inf`` and ``nan``.
        origin: World pose of the sensor (x [m], y [m], heading [rad]).
        range_min: Minimum range [m].
        range_max: Maximum range [m].
        stamp: When the sweep was taken [s], on the clock of the tick's ``time`` (keyword).
    """

    angles: NDArray[np.float64]
    ranges: NDArray[np.float64]
    origin: tuple[float, float, float]
    range_min: float
    range_max: float
    stamp: float = field(default=0.0, kw_only=True)

    def __post_init__(self) -> None:
        # a scan is made every tick: the common case (float64 arrays, float fields) is fast
        angles, ranges = self.angles, self.ranges
        if not (type(angles) is np.ndarray and angles.dtype == np.float64 and angles.ndim == 1):
            object.__setattr__(self, "angles", angles := _beams(angles, "Scan.angles"))
        if not (type(ranges) is np.ndarray and ranges.dtype == np.float64 and ranges.ndim == 1):
            object.__setattr__(self, "ranges", ranges := _beams(ranges, "Scan.ranges"))
        if angles.shape != ranges.shape:
            raise InputError(
                f"Scan: {angles.shape[0]} angles but {ranges.shape[0]} ranges (one angle per beam)"
            )
        if not _finite(angles):
            raise InputError("Scan.angles: every angle must be a finite number")
        o = self.origin
        if not (
            type(o) is tuple
            and len(o) == 3
            and type(o[0]) is float
            and type(o[1]) is float
            and type(o[2]) is float
        ):
            try:
                values = tuple(real(v, "Scan.origin") for v in o)
            except TypeError:
                values = ()
            if len(values) != 3:
                raise InputError(f"Scan.origin: expected (x, y, heading), got {o!r}")
            object.__setattr__(self, "origin", values)
        lo, hi = self.range_min, self.range_max
        if type(lo) is not float:
            object.__setattr__(self, "range_min", lo := real(lo, "Scan.range_min"))
        if type(hi) is not float:
            object.__setattr__(self, "range_max", hi := real(hi, "Scan.range_max"))
        if not (0.0 <= lo < hi and lo < math.inf):  # NaN fails too
            raise InputError(
                f"Scan.range_min, Scan.range_max: expected 0 <= range_min < range_max, "
                f"got {self.range_min!r}, {self.range_max!r}"
            )
        if type(self.stamp) is not float:
            object.__setattr__(self, "stamp", real(self.stamp, "Scan.stamp"))

    @classmethod
    def _trusted(
        cls,
        angles: NDArray[np.float64],
        ranges: NDArray[np.float64],
        origin: tuple[float, float, float],
        range_min: float,
        range_max: float,
        stamp: float,
    ) -> Scan:
        """A scan built without the checks of construction, for producers that made it valid.

        Private to the simulated sensors (:mod:`qpshare.sim.sensors`), which build one every
        tick: the caller guarantees what ``__post_init__`` would check and convert (float64
        1-D arrays of one length, finite angles, a tuple of three floats, float range limits
        with ``0 <= range_min < range_max`` and a float stamp).
        """
        scan = object.__new__(cls)
        scan.__dict__.update(
            angles=angles,
            ranges=ranges,
            origin=origin,
            range_min=range_min,
            range_max=range_max,
            stamp=stamp,
        )
        return scan

    def points(self) -> NDArray[np.float64]:
        """World points (k, 2) of the returns, the finite ranges in [range_min, range_max) [m]."""
        r = self.ranges
        ok = np.isfinite(r) & (r >= self.range_min) & (r < self.range_max) & (r > 0.0)
        a = self.angles[ok] + self.origin[2]
        r = r[ok]
        return np.stack([self.origin[0] + r * np.cos(a), self.origin[1] + r * np.sin(a)], axis=1)

    def obstacle_points(self) -> NDArray[np.float64]:
        """World points (k, 2) of every return that shows an obstacle [m].

        The returns of :meth:`points`, and ``-inf`` returns (too close to measure) placed at the
        minimum range, which is the conservative reading for collision avoidance.  ``nan``,
        ``+inf``, invalid finite ranges and a range of 0 show nothing here (for what the control
        layer makes of invalid beams, see :mod:`qpshare.control.sensing`).  Every beam is read by
        :func:`beam_range`, as the control layer reads it.
        """
        x, y, heading = self.origin
        return _obstacle_points(
            self.ranges, self.angles, x, y, heading, self.range_min, self.range_max
        )

    @classmethod
    def from_readings(
        cls,
        readings: ArrayLike,
        *,
        origin: tuple[float, float, float],
        range_min: float,
        range_max: float,
        angles: ArrayLike | None = None,
        angle_min: float | None = None,
        angle_increment: float | None = None,
        max_range_marker: float | None = None,
        too_close: Literal["nan", "-inf"] = "nan",
    ) -> Scan:
        """A scan from a driver's raw readings, converted to REP 117 before anything uses them.

        ==========================================  =================================
        raw reading r                               becomes
        ==========================================  =================================
        ``nan``, ``+inf``, ``-inf``                 itself (already REP 117)
        at or beyond ``max_range_marker``           ``+inf``: nothing within range
        ``r > range_max``                           ``+inf``: nothing within range
        ``r < range_min``, or ``r <= 0``            ``nan`` (invalid: many drivers
                                                    write 0 for "no echo"), or
                                                    ``-inf`` with ``too_close="-inf"``
        anything else                               itself
        ==========================================  =================================

        Args:
            readings: Raw ranges (n,) [m].
            origin: World pose of the sensor (x [m], y [m], heading [rad]).
            range_min: Minimum range [m].
            range_max: Maximum range [m].
            angles: Beam angles (n,) relative to the sensor's heading [rad]; or give
                ``angle_min`` and ``angle_increment`` instead.
            angle_min: Angle of the first beam [rad].
            angle_increment: Angle between beams [rad].
            max_range_marker: The value the sensor writes for "no return" (a SICK LMS in a
                CARMEN log writes its maximum range, e.g. 81.91), or None.
            too_close: What a reading below ``range_min`` means: ``"nan"`` (invalid, the
                default) or ``"-inf"`` (an object too close to measure, which
                :meth:`obstacle_points` places at ``range_min``).

        Returns:
            The scan; ``ranges`` is a new array.

        Raises:
            ValueError: The angles are missing or given twice, their count differs from the
                readings', or ``too_close`` is neither value.
        """
        r = np.array(readings, dtype=np.float64).reshape(-1)
        if angles is not None:
            if angle_min is not None or angle_increment is not None:
                raise ValueError("Scan.from_readings: give angles or angle_min/increment, not both")
            a = np.asarray(angles, dtype=np.float64).reshape(-1)
        elif angle_min is not None and angle_increment is not None:
            a = angle_min + angle_increment * np.arange(r.shape[0], dtype=np.float64)
        else:
            raise ValueError("Scan.from_readings: give angles, or angle_min and angle_increment")
        if a.shape != r.shape:
            raise ValueError(
                f"Scan.from_readings: {r.shape[0]} readings but {a.shape[0]} beam angles"
            )
        if too_close not in ("nan", "-inf"):
            raise ValueError(
                f"Scan.from_readings: too_close must be 'nan' or '-inf', not {too_close!r}"
            )
        marker = math.inf if max_range_marker is None else float(max_range_marker)
        _to_rep117(r, float(range_min), float(range_max), marker, too_close == "-inf")
        x, y, heading = origin
        return cls(a, r, (float(x), float(y), float(heading)), float(range_min), float(range_max))


@njit(cache=True)
def _finite(values: NDArray[np.float64]) -> bool:
    acc = 0.0
    for i in range(values.shape[0]):
        acc += values[i] * 0.0  # NaN for a NaN or an infinity
    return math.isfinite(acc)


@njit(cache=True, inline="always")
def beam_range(r: float, range_min: float, range_max: float) -> float:
    """Where one beam's REP 117 reading puts a return [m]; the one reading of a beam.

    Args:
        r: The beam's range [m].
        range_min: The scan's minimum range [m].
        range_max: The scan's maximum range [m].

    Returns:
        ``range_min`` for ``-inf`` (closer than the laser measures), the reading itself for a
        valid range (``range_min <= r < range_max`` and ``r > 0``), ``+inf`` when nothing is
        within range, and NaN when the beam is invalid: NaN, a finite value out of range, or 0
        (a point at the sensor itself).
    """
    if r == -np.inf:
        return range_min
    if r == np.inf:
        return np.inf
    if range_min <= r < range_max and r > 0.0:
        return r
    return np.nan


@njit(cache=True)
def beam_ranges(
    ranges: NDArray[np.float64], range_min: float, range_max: float
) -> NDArray[np.float64]:
    """:func:`beam_range` of every beam: where each reading puts a return [m] (NaN: invalid).

    Args:
        ranges: The beams' ranges (n,) [m].
        range_min: The scan's minimum range [m].
        range_max: The scan's maximum range [m].
    """
    out = np.empty(ranges.shape[0])
    for i in range(ranges.shape[0]):
        out[i] = beam_range(ranges[i], range_min, range_max)
    return out


@njit(cache=True)
def _obstacle_points(
    ranges: NDArray[np.float64],
    angles: NDArray[np.float64],
    x: float,
    y: float,
    heading: float,
    range_min: float,
    range_max: float,
) -> NDArray[np.float64]:
    out = np.empty((ranges.shape[0], 2))
    k = 0
    for i in range(ranges.shape[0]):
        r = beam_range(ranges[i], range_min, range_max)
        if not math.isfinite(r):
            continue
        a = angles[i] + heading
        out[k, 0] = x + r * math.cos(a)
        out[k, 1] = y + r * math.sin(a)
        k += 1
    return out[:k].copy()


@njit(cache=True)
def _to_rep117(
    r: NDArray[np.float64], range_min: float, range_max: float, marker: float, minus_inf: bool
) -> None:
    """Map raw readings to REP 117 in place (the table of :meth:`Scan.from_readings`)."""
    for i in range(r.shape[0]):
        v = r[i]
        if not math.isfinite(v):
            continue
        if v >= marker or v > range_max:
            r[i] = np.inf
        elif v < range_min or v <= 0.0:
            r[i] = -np.inf if minus_inf else np.nan
