"""A short memory of sensed returns, so obstacles that slip out of the sensors' view still count.

The front laser sees 180° ahead of its mount and the IR sensors a few narrow cones, so an
obstacle the chair is sliding past soon lies beside it, unseen, just when a turn would swing the
chair into it.  Keeping recent returns in the world frame (which the perfect state estimate of
the paper's §2.1 allows) closes that blind spot.  A remembered return is forgotten when a beam of
the current laser scan passes through where it was (the ray-tracing clearing of costmaps: a
person who walked away is not remembered), when the chair has travelled some way since it was
last seen, when the chair is far from it, or, as a backstop, when it is very old.  Age counts in
distance travelled, not in time: a chair that waits beside a door frame for the way to clear
must still know the frame is there when it moves on, and neither the laser (ahead of q) nor the
side IR cones (at the axle) see it there.

Returns within ``reach`` of q are never aged at all, neither by travel nor by time: only a
current beam that shows the space free clears them.  A chair circling a pillar it saw once, or
standing beside it for minutes, keeps it however far it has driven since; what it cannot see now
is not free.  ``reach`` is the distance from which the chair can come back beside a return
without driving toward it (turning, curling round it, reversing), which the laser would see:
issue 11 found chairs that forgot a pillar 1.2 m away (beyond the old radius) or after 1.5 m of
travel round it and later swung into it.  The lattice bounds the memory to a few thousand cells
within ``radius``, so nothing grows without bound.  Returns are merged on the lattice, the
newest winning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from qpshare.control.scan import Scan

__all__ = ["ReturnMemory"]


@njit(cache=True)
def _merge(
    new: NDArray[np.float64],
    old: NDArray[np.float64],
    old_t: NDArray[np.float64],
    old_odo: NDArray[np.float64],
    t: float,
    odo: float,
    qx: float,
    qy: float,
    radius: float,
    reach: float,
    horizon: float,
    travel: float,
    cell: float,
    scan_x: float,
    scan_y: float,
    scan_heading: float,
    a0: float,
    da: float,
    ranges: NDArray[np.float64],
    margin: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    n_new = new.shape[0]
    total = n_new + old.shape[0]
    pts = np.empty((total, 2))
    times = np.empty(total)
    odos = np.empty(total)
    keys = np.empty(total, dtype=np.int64)
    keep = np.zeros(total, dtype=np.bool_)
    nb = ranges.shape[0]
    for i in range(total):
        if i < n_new:
            x, y, ti, oi = new[i, 0], new[i, 1], t, odo
        else:
            x, y, ti, oi = (
                old[i - n_new, 0],
                old[i - n_new, 1],
                old_t[i - n_new],
                old_odo[i - n_new],
            )
            beside = math.hypot(x - qx, y - qy) <= reach
            if not beside and (t - ti > horizon or odo - oi > travel):
                continue
            if nb > 1:
                dx, dy = x - scan_x, y - scan_y
                b = math.atan2(dy, dx) - scan_heading
                b = (b + math.pi) % (2.0 * math.pi) - math.pi
                j = int(math.floor((b - a0) / da + 0.5))
                if 0 <= j < nb and abs(b - (a0 + j * da)) <= 0.5 * da:
                    seen = ranges[j]
                    if not math.isnan(seen) and seen > math.hypot(dx, dy) + margin:
                        continue
        if math.hypot(x - qx, y - qy) > radius:
            continue
        pts[i, 0] = x
        pts[i, 1] = y
        times[i] = ti
        odos[i] = oi
        keys[i] = (int(math.floor(x / cell)) << 32) ^ (int(math.floor(y / cell)) & 0xFFFFFFFF)
        keep[i] = True
    idx = np.flatnonzero(keep)
    if idx.shape[0] == 0:
        return np.zeros((0, 2)), np.zeros(0), np.zeros(0)
    # newest first wins: a stable sort by key keeps the earliest (newest) index of each key
    order = idx[np.argsort(keys[idx], kind="mergesort")]
    out_n = 0
    sel = np.empty(order.shape[0], dtype=np.int64)
    last = 0
    for k in range(order.shape[0]):
        key = keys[order[k]]
        if k == 0 or key != last:
            sel[out_n] = order[k]
            out_n += 1
            last = key
    sel = np.sort(sel[:out_n])
    return pts[sel].copy(), times[sel].copy(), odos[sel].copy()


@dataclass
class ReturnMemory:
    """World points of recent returns.

    Attributes:
        travel: A return is forgotten once q has travelled this far since it was last seen [m].
        horizon: ... or once it is this old, however still the chair stood [s].
        radius: Only returns within this distance of the chair are kept [m].
        reach: Returns within this distance of q are never aged out, only cleared by a beam
            that passes through them [m]; at most ``radius``.
        cell: Lattice size on which returns are merged [m].
        clear_margin: A beam clears a remembered return only if it reaches this much beyond it
            [m].
    """

    travel: float = 1.5
    horizon: float = 60.0
    radius: float = 2.0
    reach: float = 1.5
    cell: float = 0.04
    clear_margin: float = 0.1
    _points: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)), repr=False)
    _times: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0), repr=False)
    _odos: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0), repr=False)
    _odometer: float = field(default=0.0, repr=False)
    _last_q: NDArray[np.float64] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        for name in ("travel", "horizon", "radius", "cell", "clear_margin"):
            value = getattr(self, name)
            if not (value > 0.0):  # NaN fails too
                raise ValueError(f"ReturnMemory.{name}: expected a positive number, got {value}")
        if not (0.0 <= self.reach <= self.radius):
            raise ValueError(
                f"ReturnMemory.reach: expected a number in [0, radius={self.radius}], "
                f"got {self.reach}"
            )

    def clear(self) -> None:
        """Forget everything."""
        self._points = np.zeros((0, 2))
        self._times = np.zeros(0)
        self._odos = np.zeros(0)
        self._odometer = 0.0
        self._last_q = None

    @property
    def points(self) -> NDArray[np.float64]:
        """The remembered world points (k, 2) [m]."""
        return self._points.copy()

    def update(
        self,
        points: ArrayLike,
        q: ArrayLike,
        t: float,
        scan: Scan | None = None,
        keep: ArrayLike | None = None,
    ) -> NDArray[np.float64]:
        """Add a scan's returns and give back every remembered return near the chair.

        Args:
            points: World points (k, 2) sensed at time t [m].
            q: The chair's controlled point [m].
            t: Time [s].
            scan: The current laser scan (evenly spaced beams), whose beams clear the
                remembered returns they pass through.
            keep: Which of the points to remember (k,); None remembers all.  The others are
                given back this once, after the remembered ones, and are then forgotten: a
                mapping layer that has not borne a return out (one noisy return beside a known
                wall) keeps it from being remembered, where no beam hitting that wall would
                ever clear it.

        Returns:
            Remembered world points (m, 2) within ``radius`` of q, merged on the lattice, and
            then the points not kept.
        """
        new = np.ascontiguousarray(points, dtype=float).reshape(-1, 2)
        passing = np.zeros((0, 2))
        if keep is not None:
            mask = np.asarray(keep, dtype=bool).reshape(-1)
            if mask.shape != (len(new),):
                raise ValueError(f"keep: expected {len(new)} booleans, got shape {mask.shape}")
            if not mask.all():
                passing = new[~mask]
                new = np.ascontiguousarray(new[mask])
        q_now = np.asarray(q, dtype=float).reshape(2)
        qx, qy = float(q_now[0]), float(q_now[1])
        if self._last_q is not None:
            self._odometer += math.hypot(qx - self._last_q[0], qy - self._last_q[1])
        self._last_q = q_now.copy()
        if scan is not None and len(scan.angles) > 1:
            sx, sy, sh = scan.origin
            a0 = float(scan.angles[0])
            da = float(scan.angles[1] - scan.angles[0])
            ranges = np.ascontiguousarray(scan.ranges, dtype=float)
        else:
            sx = sy = sh = a0 = 0.0
            da = 1.0
            ranges = np.zeros(0)
        self._points, self._times, self._odos = _merge(
            new,
            self._points,
            self._times,
            self._odos,
            float(t),
            self._odometer,
            qx,
            qy,
            self.radius,
            self.reach,
            self.horizon,
            self.travel,
            self.cell,
            sx,
            sy,
            sh,
            a0,
            da,
            ranges,
            self.clear_margin,
        )
        if len(passing):
            return np.vstack([self._points, passing])
        return self._points.copy()
