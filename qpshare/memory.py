"""A short memory of sensed returns, so obstacles that slip out of the sensors' view still count.

The front laser sees 180° ahead of its mount and the IR sensors a few narrow cones behind, so an
obstacle the chair is sliding past soon lies beside it, unseen, just when a turn would swing the
chair into it.  Keeping the returns of the last seconds (in the world frame, which the perfect
state estimate of the paper's §2.1 allows) closes that blind spot.  A remembered return is
forgotten when a beam of a current scan passes through where it was (the ray-tracing clearing of
costmaps: a person who walked away is not remembered), when it is older than the horizon, or
when the chair is far from it.  Returns are merged on a fine lattice, the newest winning, so the
memory stays small.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qpshare.sensors import Scan

__all__ = ["ReturnMemory"]


@dataclass
class ReturnMemory:
    """World points of recent returns.

    Attributes:
        horizon: How long a return is remembered [s]; 0 remembers nothing but the current scan.
        radius: Only returns within this distance of the chair are kept [m].
        cell: Lattice size on which returns are merged [m].
        clear_margin: A beam clears a remembered return only if it reaches this much beyond it
            [m].
    """

    horizon: float = 10.0
    radius: float = 2.0
    cell: float = 0.04
    clear_margin: float = 0.1
    _points: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)), repr=False)
    _times: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0), repr=False)

    def clear(self) -> None:
        """Forget everything."""
        self._points = np.zeros((0, 2))
        self._times = np.zeros(0)

    def _cleared(self, pts: NDArray[np.float64], scan: Scan) -> NDArray[np.bool_]:
        """Remembered points that a beam of the scan passed through."""
        ox, oy, heading = scan.origin
        d = pts - np.array([ox, oy])
        dist = np.hypot(d[:, 0], d[:, 1])
        bearing = np.arctan2(d[:, 1], d[:, 0]) - heading
        bearing = (bearing + np.pi) % (2.0 * np.pi) - np.pi
        angles = scan.angles
        if len(angles) < 2:
            return np.zeros(len(pts), dtype=bool)
        step = angles[1] - angles[0]
        idx = np.rint((bearing - angles[0]) / step).astype(np.int64)
        inside = (
            (idx >= 0)
            & (idx < len(angles))
            & (np.abs(bearing - angles[np.clip(idx, 0, len(angles) - 1)]) <= 0.5 * step)
        )
        seen = np.where(inside, scan.ranges[np.clip(idx, 0, len(angles) - 1)], -np.inf)
        seen = np.where(np.isnan(seen), -np.inf, seen)
        cleared: NDArray[np.bool_] = inside & (seen > dist + self.clear_margin)
        return cleared

    def update(
        self, points: ArrayLike, q: ArrayLike, t: float, scans: tuple[Scan, ...] = ()
    ) -> NDArray[np.float64]:
        """Add a scan's returns and give back every remembered return near the chair.

        Args:
            points: World points (k, 2) sensed at time t [m].
            q: The chair's controlled point [m].
            t: Time [s].
            scans: Current scans whose beams clear the remembered returns they pass through
                (beams of evenly spaced scans only).

        Returns:
            Remembered world points (m, 2) within ``radius`` of q, merged on the lattice.
        """
        new = np.asarray(points, dtype=float).reshape(-1, 2)
        old, old_t = self._points, self._times
        for scan in scans:
            if len(old):
                keep_old = ~self._cleared(old, scan)
                old, old_t = old[keep_old], old_t[keep_old]
        self._points, self._times = old, old_t
        pts = np.vstack([new, self._points])
        times = np.concatenate([np.full(len(new), t), self._times])
        qq = np.asarray(q, dtype=float).reshape(2)
        keep = (t - times <= self.horizon) & (np.hypot(*(pts - qq).T) <= self.radius)
        pts, times = pts[keep], times[keep]
        if len(pts):
            keys = np.floor(pts / self.cell).astype(np.int64)
            _, first = np.unique(keys, axis=0, return_index=True)
            first.sort()
            pts, times = pts[first], times[first]
        self._points, self._times = pts, times
        out: NDArray[np.float64] = pts.copy()
        return out
