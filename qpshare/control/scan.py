"""What a range sensor hands over: one sweep as REP 117 ranges, in the world frame.

This is the type a real laser driver's message becomes before the control layer uses it (the
simulated sensors in :mod:`qpshare.sim.sensors` produce it too).  Ranges follow REP 117:
``+inf`` means no return within range, ``-inf`` an object closer than the minimum range, ``nan``
an invalid reading (a dropout).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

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
        """World points (k, 2) of the finite returns [m]."""
        ok = np.isfinite(self.ranges)
        a = self.angles[ok] + self.origin[2]
        r = self.ranges[ok]
        return np.stack([self.origin[0] + r * np.cos(a), self.origin[1] + r * np.sin(a)], axis=1)

    def obstacle_points(self) -> NDArray[np.float64]:
        """World points (k, 2) of every return that shows an obstacle [m].

        Finite returns, and ``-inf`` returns (too close to measure) placed at the minimum range,
        which is the conservative reading for collision avoidance.  ``nan`` and ``+inf`` show
        nothing.
        """
        x, y, heading = self.origin
        return _obstacle_points(self.ranges, self.angles, x, y, heading, self.range_min)


@njit(cache=True)
def _obstacle_points(
    ranges: NDArray[np.float64],
    angles: NDArray[np.float64],
    x: float,
    y: float,
    heading: float,
    range_min: float,
) -> NDArray[np.float64]:
    out = np.empty((ranges.shape[0], 2))
    k = 0
    for i in range(ranges.shape[0]):
        r = ranges[i]
        if r == -np.inf:
            r = range_min
        elif not math.isfinite(r):
            continue
        a = angles[i] + heading
        out[k, 0] = x + r * math.cos(a)
        out[k, 1] = y + r * math.sin(a)
        k += 1
    return out[:k].copy()
