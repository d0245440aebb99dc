"""What a range sensor hands over: one sweep as REP 117 ranges, in the world frame.

This is the type a real laser driver's message becomes before the control layer uses it (the
simulated sensors in :mod:`qpshare.sim.sensors` produce it too).  Ranges follow REP 117:
``+inf`` means no return within range, ``-inf`` an object closer than the minimum range, ``nan``
an invalid reading (a dropout).  A driver's raw readings become REP 117 through
:meth:`Scan.from_readings`; a finite reading outside [``range_min``, ``range_max``] that still
reaches a Scan shows nothing (it is no measurement), so a "no return" reading of 0.0 is never
an obstacle inside the chair.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

__all__ = ["Scan"]


@dataclass(frozen=True)
class Scan:
    """One sweep of a range sensor.

    Attributes:
        angles: Beam angles relative to the sensor's heading (n,) [rad].
        ranges: Ranges (n,) [m], with the REP 117 values ``+inf``, ``-inf`` and ``nan``.
        origin: World pose of the sensor (x [m], y [m], heading [rad]).
        range_min: Minimum range [m].
        range_max: Maximum range [m].
    """

    angles: NDArray[np.float64]
    ranges: NDArray[np.float64]
    origin: tuple[float, float, float]
    range_min: float
    range_max: float

    def points(self) -> NDArray[np.float64]:
        """World points (k, 2) [m] of the finite returns from range_min to range_max."""
        r = self.ranges
        ok = np.isfinite(r) & (r >= self.range_min) & (r <= self.range_max) & (r > 0.0)
        a = self.angles[ok] + self.origin[2]
        r = self.ranges[ok]
        return np.stack([self.origin[0] + r * np.cos(a), self.origin[1] + r * np.sin(a)], axis=1)

    def obstacle_points(self) -> NDArray[np.float64]:
        """World points (k, 2) of every return that shows an obstacle [m].

        Finite returns within [range_min, range_max], and ``-inf`` returns (too close to
        measure) placed at the minimum range, which is the conservative reading for collision
        avoidance.  ``nan`` and ``+inf`` show nothing, and neither does a finite reading outside
        [range_min, range_max] or of 0 or less, which no REP 117 driver hands over (see
        :meth:`from_readings`).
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
        r = ranges[i]
        if r == -np.inf:
            r = range_min
        elif not (math.isfinite(r) and range_min <= r <= range_max and r > 0.0):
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
