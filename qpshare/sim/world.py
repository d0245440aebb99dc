"""The true world: the static grid plus unmodelled obstacles the map does not know.

Sensors see the true world; the planner sees only the nominal map.  Unmodelled obstacles are
circles and polygons, static or moving (constant velocity, or along waypoints: a person
crossing a corridor).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qpshare.planning import _edt
from qpshare.planning.grid import OccupancyGrid
from qpshare.sim import _raycast

__all__ = [
    "Circle",
    "ConstantVelocity",
    "Motion",
    "Polygon",
    "Snapshot",
    "Static",
    "Tracked",
    "Waypoints",
    "World",
    "obstacle_distance",
]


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


@dataclass(frozen=True)
class Circle:
    """A round unmodelled obstacle (a person, a bin, a pillar).

    Attributes:
        center: Position at t = 0 (x, y) [m].
        radius: Radius [m].
        motion: How it moves.
    """

    center: tuple[float, float]
    radius: float
    motion: Motion = field(default_factory=Static)

    def __post_init__(self) -> None:
        if not math.isfinite(self.radius) or self.radius <= 0.0:
            raise ValueError(f"Circle.radius: expected a positive number, got {self.radius}")
        if not all(math.isfinite(v) for v in self.center):
            raise ValueError(f"Circle.center: expected finite numbers, got {self.center}")

    def center_at(self, t: float) -> NDArray[np.float64]:
        """Centre at time t [m]."""
        return np.asarray(self.center, dtype=float) + self.motion.offset(t)


@dataclass(frozen=True)
class Polygon:
    """A polygonal unmodelled obstacle (a table, a box), simple and closed.

    Attributes:
        vertices: Corners (k >= 3) at t = 0, in order [m].
        motion: How it moves.
    """

    vertices: tuple[tuple[float, float], ...]
    motion: Motion = field(default_factory=Static)

    def __post_init__(self) -> None:
        v = np.asarray(self.vertices, dtype=float)
        if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3 or not np.all(np.isfinite(v)):
            raise ValueError(
                f"Polygon.vertices: expected at least 3 finite (x, y), got {self.vertices}"
            )

    def vertices_at(self, t: float) -> NDArray[np.float64]:
        """Corners at time t (k, 2) [m]."""
        return np.asarray(self.vertices, dtype=float) + self.motion.offset(t)


Obstacle = Circle | Polygon


@dataclass(frozen=True)
class Snapshot:
    """The unmodelled obstacles at one instant, as arrays.

    Attributes:
        time: The instant [s].
        circles: Array (k, 3) of (x, y, radius) [m].
        segments: Array (m, 4) of polygon edges (ax, ay, bx, by) [m].
        shift: Displacement (p, 2) of each polygon at this instant [m].
    """

    time: float
    circles: NDArray[np.float64]
    segments: NDArray[np.float64]
    shift: NDArray[np.float64]
    _base: list[NDArray[np.float64]] = field(default_factory=list, repr=False)

    @property
    def polygons(self) -> tuple[NDArray[np.float64], ...]:
        """Corners of each polygon at this instant [m]."""
        return tuple(v + s for v, s in zip(self._base, self.shift, strict=True))


class _Motions:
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


def _point_in_polygon(p: NDArray[np.float64], poly: NDArray[np.float64]) -> bool:
    x, y = float(p[0]), float(p[1])
    inside = False
    k = len(poly)
    for i in range(k):
        x1, y1 = poly[i]
        x2, y2 = poly[(i + 1) % k]
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


def _point_segment_distance(
    p: NDArray[np.float64], seg: NDArray[np.float64]
) -> NDArray[np.float64]:
    a = seg[:, 0:2]
    e = seg[:, 2:4] - a
    ee = np.einsum("ij,ij->i", e, e)
    t = np.clip(np.einsum("ij,ij->i", p - a, e) / np.where(ee > 0, ee, 1.0), 0.0, 1.0)
    closest = a + t[:, None] * e
    out: NDArray[np.float64] = np.hypot(*(p - closest).T)
    return out


def obstacle_distance(obstacle: Circle | Polygon, point: ArrayLike, t: float) -> float:
    """Distance from a point to one unmodelled obstacle where it stands at time t [m].

    Args:
        obstacle: A circle or a polygon.
        point: World point (x, y) [m].
        t: Time [s].

    Returns:
        The distance, 0 inside the obstacle.
    """
    p = np.asarray(point, dtype=float).reshape(2)
    if isinstance(obstacle, Circle):
        return max(0.0, float(np.hypot(*(p - obstacle.center_at(t)))) - obstacle.radius)
    v = obstacle.vertices_at(t)
    if _point_in_polygon(p, v):
        return 0.0
    return float(_point_segment_distance(p, np.hstack([v, np.roll(v, -1, axis=0)])).min())


class World:
    """The static grid plus unmodelled obstacles.

    Args:
        grid: The true static map (walls and furniture that are in the map).
        obstacles: Unmodelled obstacles, unknown to the planner.
    """

    def __init__(self, grid: OccupancyGrid, obstacles: Sequence[Obstacle] = ()) -> None:
        self.grid = grid
        self.obstacles: tuple[Obstacle, ...] = tuple(obstacles)
        self._occ = _raycast.pad(grid.occupied)
        self._blocks = _raycast.blocks(grid.occupied)
        self._near: NDArray[np.uint8] | None = None
        self._cache: tuple[float, Snapshot, NDArray[np.float64], NDArray[np.float64]] | None = None
        # Shapes at t = 0 and, for straight-line motions, their velocities: a snapshot is then
        # a few array operations; only other motions (waypoints) are evaluated one by one.
        circles = [o for o in self.obstacles if isinstance(o, Circle)]
        polys = [o for o in self.obstacles if isinstance(o, Polygon)]
        self._circles0 = np.array([(*o.center, o.radius) for o in circles], float).reshape(-1, 3)
        self._grid_radii = self._circles0[:, 2] / grid.resolution
        self._circle_motion = [o.motion for o in circles]
        self._circle_moves = _Motions(self._circle_motion)
        self._poly0 = [np.asarray(o.vertices, dtype=float) for o in polys]
        self._poly_motion = [o.motion for o in polys]
        self._poly_moves = _Motions(self._poly_motion)
        edges = [np.hstack([v, np.roll(v, -1, axis=0)]) for v in self._poly0]
        self._segments0 = np.vstack(edges) if edges else np.zeros((0, 4))
        self._seg_owner = np.repeat(np.arange(len(polys)), [len(v) for v in self._poly0])
        self._static = all(isinstance(m, Static) for m in self._circle_motion + self._poly_motion)
        x0, y0, yaw = grid.origin
        c, s = math.cos(yaw), math.sin(yaw)
        self._to_grid = np.array([[c, -s], [s, c]]) / grid.resolution
        self._grid_origin = np.array([x0, y0])
        # polygons that all stand still have the same edges at every instant
        fixed = all(isinstance(m, Static) for m in self._poly_motion)
        self._fixed_polygons = self._polygons(0.0) if fixed else None

    @property
    def blocks(self) -> NDArray[np.uint8]:
        """Coarse blocks the ray caster skips empty space with (see :func:`_raycast.blocks`)."""
        return self._blocks

    @property
    def _nearest(self) -> NDArray[np.uint8]:
        # Distance from each cell's centre to the nearest occupied box, rounded up [cells]; 255
        # for 255 or more.  One byte a cell (4 MB for 2000 x 2000), computed at the first use.
        if self._near is None:
            occupied = self.grid.occupied
            near = np.full(occupied.shape, 255, dtype=np.uint8)
            if occupied.any():
                d = np.ceil(np.sqrt(_edt.squared_box_edt(np.ascontiguousarray(occupied))))
                near = np.minimum(d, 255.0).astype(np.uint8)
            self._near = near
        return self._near

    @property
    def occupancy(self) -> NDArray[np.uint8]:
        """The static grid as the ray caster reads it (uint8, padded: see :func:`_raycast.pad`)."""
        return self._occ

    def snapshot(self, t: float) -> Snapshot:
        """The unmodelled obstacles at time t.

        Args:
            t: Time [s].

        Returns:
            Their shapes as arrays.
        """
        return self._shapes(t)[1]

    def grid_shapes(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The unmodelled obstacles at time t in grid units, as the ray caster reads them.

        Args:
            t: Time [s].

        Returns:
            Circles (k, 3) as (x, y, radius) and segments (m, 4) [cells].
        """
        _, _, circles, segments = self._shapes(t)
        return circles, segments

    def _shapes(self, t: float) -> tuple[float, Snapshot, NDArray[np.float64], NDArray[np.float64]]:
        # One snapshot per instant: the laser, the IR sensors and the clearance share it; a
        # world whose obstacles all stand still has one snapshot for all time.
        cache = self._cache
        if cache is not None and (cache[0] == t or self._static):
            return cache
        to_grid, origin = self._to_grid, self._grid_origin
        circles = self._circles0.copy()
        gc = np.empty_like(circles)
        if len(circles):
            circles[:, :2] += self._circle_moves.at(t)
            gc[:, :2] = (circles[:, :2] - origin) @ to_grid
            gc[:, 2] = self._grid_radii
        segments, shift, gs = self._fixed_polygons or self._polygons(t)
        snap = Snapshot(time=t, circles=circles, segments=segments, shift=shift, _base=self._poly0)
        self._cache = (t, snap, gc, gs)
        return self._cache

    def _polygons(
        self, t: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        # The polygons' edges at time t [m], their shifts [m] and the edges in grid units [cells].
        segments = self._segments0.copy()
        gs = np.empty_like(segments)
        shift = np.zeros((0, 2))
        if len(self._poly0):
            shift = self._poly_moves.at(t)
            moved = shift[self._seg_owner]
            segments[:, :2] += moved
            segments[:, 2:] += moved
            gs[:, :2] = (segments[:, :2] - self._grid_origin) @ self._to_grid
            gs[:, 2:] = (segments[:, 2:] - self._grid_origin) @ self._to_grid
        return segments, shift, gs

    def invalidate(self) -> None:
        """Forget the cached snapshot (after a :class:`Tracked` body was recorded anew)."""
        self._cache = None

    def without_obstacles(self) -> World:
        """The same static grid with no unmodelled obstacle (the world the planner assumes)."""
        return World(self.grid)

    def distance(self, point: ArrayLike, t: float, max_distance: float = 3.0) -> float:
        """Distance from a point to the nearest obstacle, static or unmodelled [m].

        Args:
            point: World point (x, y) [m].
            t: Time [s].
            max_distance: Static cells further than this are not searched [m].

        Returns:
            The distance, 0 inside an obstacle; ``inf`` when nothing is within reach.
        """
        p = np.asarray(point, dtype=float).reshape(2)
        gx, gy = self.grid.point_to_grid(float(p[0]), float(p[1]))
        res = self.grid.resolution
        reach = max_distance / res
        r, c = math.floor(gy), math.floor(gx)
        rows, cols = self.grid.shape
        if 0 <= r < rows and 0 <= c < cols:
            # the nearest occupied box is within the cell's own distance plus half its diagonal:
            # searching no further finds the same box, and the same distance
            near = int(self._nearest[r, c])
            if near < 255:
                reach = min(reach, near + 0.7072)
        d = _raycast.grid_clearance(self._occ, gx, gy, reach) * res
        snap = self.snapshot(t)
        if len(snap.circles):
            gap = np.hypot(*(snap.circles[:, :2] - p).T) - snap.circles[:, 2]
            d = min(d, max(0.0, float(gap.min())))
        if len(snap.segments):
            d = min(d, float(_point_segment_distance(p, snap.segments).min()))
            if any(_point_in_polygon(p, poly) for poly in snap.polygons):
                d = 0.0
        return float(d)

    def clearance(self, q: ArrayLike, radius: float, t: float, max_distance: float = 3.0) -> float:
        """Gap between the chair's disc and the nearest obstacle [m]; negative when overlapping.

        Args:
            q: Disc centre [m].
            radius: Disc radius [m].
            t: Time [s].
            max_distance: Search radius beyond the disc [m].

        Returns:
            ``distance(q) - radius``; ``inf`` when nothing lies within reach.
        """
        return self.distance(q, t, max_distance + radius) - radius

    def collides(self, q: ArrayLike, radius: float, t: float) -> bool:
        """Whether the chair's disc overlaps any obstacle (touching counts as no collision).

        Args:
            q: Disc centre [m].
            radius: Disc radius [m].
            t: Time [s].

        Returns:
            True on overlap.
        """
        return self.clearance(q, radius, t, max_distance=0.0) < 0.0
