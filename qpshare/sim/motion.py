"""How unmodelled obstacles move: standing still, straight on, along waypoints, or as recorded.

Each motion gives an obstacle's displacement from where it stands at t = 0, and its velocity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["ConstantVelocity", "Motion", "Motions", "Static", "Tracked", "Waypoints"]


class Motion:
    """How an obstacle moves: its displacement from where it stands at t = 0."""

    def offset(self, t: float) -> NDArray[np.float64]:
        """Displacement (dx, dy) at time t [m]."""
        raise NotImplementedError

    def velocity(self, t: float) -> NDArray[np.float64]:
        """Velocity (vx, vy) at time t [m/s]."""
        raise NotImplementedError


@dataclass(frozen=True)
class Static(Motion):
    """An obstacle that does not move."""

    def offset(self, t: float) -> NDArray[np.float64]:
        """Zero displacement [m]."""
        return np.zeros(2)

    def velocity(self, t: float) -> NDArray[np.float64]:
        """Zero velocity [m/s]."""
        return np.zeros(2)


@dataclass(frozen=True)
class ConstantVelocity(Motion):
    """Straight motion at constant velocity.

    Attributes:
        vx: Velocity along x [m/s].
        vy: Velocity along y [m/s].
    """

    vx: float
    vy: float

    def offset(self, t: float) -> NDArray[np.float64]:
        """Displacement ``v t`` [m]."""
        return np.array([self.vx * t, self.vy * t])

    def velocity(self, t: float) -> NDArray[np.float64]:
        """The constant velocity [m/s]."""
        return np.array([self.vx, self.vy])


@dataclass(frozen=True)
class Waypoints(Motion):
    """Motion along a polyline of displacements at constant speed, then stop (or loop back).

    Attributes:
        points: Displacements (k, 2) to visit in order, relative to the start position [m]; the
            path starts at (0, 0).
        speed: Walking speed [m/s].
        start_time: Time at which the walk begins [s].
        loop: Walk back along the polyline and start over when at its end.
    """

    points: tuple[tuple[float, float], ...]
    speed: float
    start_time: float = 0.0
    loop: bool = False
    _cum: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _pts: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not math.isfinite(self.speed) or self.speed <= 0.0:
            raise ValueError(f"Waypoints.speed: expected a positive number, got {self.speed}")
        pts = np.vstack([np.zeros((1, 2)), np.asarray(self.points, dtype=float).reshape(-1, 2)])
        if not np.all(np.isfinite(pts)):
            raise ValueError("Waypoints.points: expected finite displacements")
        seg = np.hypot(*np.diff(pts, axis=0).T) if len(pts) > 1 else np.zeros(0)
        object.__setattr__(self, "_pts", pts)
        object.__setattr__(self, "_cum", np.concatenate([[0.0], np.cumsum(seg)]))

    def _poly(self) -> NDArray[np.float64]:
        return self._pts

    def _arc(self, t: float) -> tuple[float, float]:
        total = float(self._cum[-1])
        s = max(0.0, t - self.start_time) * self.speed
        if total == 0.0:
            return 0.0, 1.0
        if not self.loop:
            return min(s, total), 1.0 if s < total else 0.0
        s = s % (2.0 * total)
        return (s, 1.0) if s <= total else (2.0 * total - s, -1.0)

    def offset(self, t: float) -> NDArray[np.float64]:
        """Displacement along the polyline at time t [m]."""
        s, _ = self._arc(t)
        pts = self._poly()
        cum = self._cum
        i = min(int(np.searchsorted(cum, s, side="right")) - 1, len(pts) - 2)
        if i < 0:
            first: NDArray[np.float64] = pts[0].copy()
            return first
        span = cum[i + 1] - cum[i]
        f = 0.0 if span == 0.0 else (s - cum[i]) / span
        return np.asarray(pts[i] + f * (pts[i + 1] - pts[i]), dtype=float)

    def velocity(self, t: float) -> NDArray[np.float64]:
        """Velocity along the polyline at time t [m/s]."""
        if t < self.start_time:
            return np.zeros(2)
        s, direction = self._arc(t)
        pts = self._poly()
        cum = self._cum
        if direction == 0.0 or len(pts) < 2:
            return np.zeros(2)
        i = min(int(np.searchsorted(cum, s, side="right")) - 1, len(pts) - 2)
        i = max(i, 0)
        d = pts[i + 1] - pts[i]
        n = float(np.hypot(*d))
        out: NDArray[np.float64] = np.zeros(2) if n == 0.0 else direction * self.speed * d / n
        return out


class Tracked(Motion):
    """Motion recorded as it happens: another chair, moved by the simulation, not by a script.

    The simulation records where the body is at each instant before anyone looks; between
    records the last one holds.

    Args:
        start: Position of the body at t = 0 [m] (the centre its shape is given around).
    """

    def __init__(self, start: ArrayLike) -> None:
        self._start = np.asarray(start, dtype=float).reshape(2)
        self._times: list[float] = [0.0]
        self._offsets: list[NDArray[np.float64]] = [np.zeros(2)]
        self._velocity = np.zeros(2)

    def clear(self) -> None:
        """Forget every record but the start (a new episode)."""
        self._times, self._offsets, self._velocity = [0.0], [np.zeros(2)], np.zeros(2)

    def record(self, t: float, position: ArrayLike, velocity: ArrayLike) -> None:
        """Where the body is at time t [m] and how fast it moves [m/s]."""
        if t < self._times[-1]:
            raise ValueError(f"Tracked.record: time {t} is before the last record")
        offset = np.asarray(position, dtype=float).reshape(2) - self._start
        if t == self._times[-1]:
            self._offsets[-1] = offset
        else:
            self._times.append(t)
            self._offsets.append(offset)
            if len(self._times) > 4:  # only the recent past is ever asked for
                del self._times[0], self._offsets[0]
        self._velocity = np.asarray(velocity, dtype=float).reshape(2)

    def offset(self, t: float) -> NDArray[np.float64]:
        """Displacement of the last record at or before t [m]."""
        for i in range(len(self._times) - 1, -1, -1):
            if self._times[i] <= t:
                return self._offsets[i].copy()
        return self._offsets[0].copy()

    def velocity(self, t: float) -> NDArray[np.float64]:
        """The velocity last recorded [m/s]."""
        return self._velocity.copy()


class Motions:
    """Displacements of several obstacles: straight-line ones as one array operation."""

    def __init__(self, motions: list[Motion]) -> None:
        self.velocity = np.array(
            [(m.vx, m.vy) if isinstance(m, ConstantVelocity) else (0.0, 0.0) for m in motions],
            dtype=float,
        ).reshape(-1, 2)
        self.other = [
            (i, m) for i, m in enumerate(motions) if not isinstance(m, ConstantVelocity | Static)
        ]

    def at(self, t: float) -> NDArray[np.float64]:
        """Displacements (k, 2) at time t [m]."""
        out: NDArray[np.float64] = self.velocity * t
        for i, m in self.other:
            out[i] = m.offset(t)
        return out
