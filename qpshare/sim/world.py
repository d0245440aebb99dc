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
from qpshare.sim.motion import ConstantVelocity, Motion, Motions, Static, Tracked, Waypoints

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
        self._near: NDArray[np.uint8] | None = None
        self._space: NDArray[np.uint8] | None = None
        # (t, circles [m], (segments [m], shift [m], segments [cells]), circles [cells]) of the
        # last instant asked for, and its Snapshot, built only when someone asks for it
        self._cache: (
            tuple[
                float,
                NDArray[np.float64],
                tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]],
                NDArray[np.float64],
            ]
            | None
        ) = None
        self._snap: Snapshot | None = None
        # Shapes at t = 0 and, for straight-line motions, their velocities: a snapshot is then
        # a few array operations; only other motions (waypoints) are evaluated one by one.
        circles = [o for o in self.obstacles if isinstance(o, Circle)]
        polys = [o for o in self.obstacles if isinstance(o, Polygon)]
        self._circles0 = np.array([(*o.center, o.radius) for o in circles], float).reshape(-1, 3)
        self._centres0 = np.ascontiguousarray(self._circles0[:, :2])
        self._grid_circles0 = np.zeros_like(self._circles0)  # the radii column [cells]
        self._grid_circles0[:, 2] = self._circles0[:, 2] / grid.resolution
        self._circle_motion = [o.motion for o in circles]
        self._circle_moves = Motions(self._circle_motion)
        self._poly0 = [np.asarray(o.vertices, dtype=float) for o in polys]
        self._poly_motion = [o.motion for o in polys]
        self._poly_moves = Motions(self._poly_motion)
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
    def free_space(self) -> NDArray[np.uint8]:
        """The static grid as the ray caster walks it (see :func:`_raycast.free_space`)."""
        if self._space is None:
            self._near, self._space = self._distances()
        return self._space

    @property
    def _nearest(self) -> NDArray[np.uint8]:
        # Distance from each cell's centre to the nearest occupied box, rounded up [cells]; 255
        # for 255 or more.  One byte a cell (4 MB for 2000 x 2000), computed at the first use.
        if self._near is None:
            self._near, self._space = self._distances()
        return self._near

    def _distances(self) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
        # One exact distance transform of the static grid, read by the clearance and the rays
        occupied = np.ascontiguousarray(self.grid.occupied)
        squared = _edt.squared_box_edt(occupied)
        near = np.full(occupied.shape, 255, dtype=np.uint8)
        if occupied.any():
            near = np.minimum(np.ceil(np.sqrt(squared)), 255.0).astype(np.uint8)
        return near, _raycast.free_space(occupied, squared)

    @property
    def occupancy(self) -> NDArray[np.uint8]:
        """The static grid as the clearance reads it (uint8, padded: see :func:`_raycast.pad`)."""
        return self._occ

    def snapshot(self, t: float) -> Snapshot:
        """The unmodelled obstacles at time t.

        Args:
            t: Time [s].

        Returns:
            Their shapes as arrays.
        """
        t0, centres, (segments, shift, _), _ = self._shapes(t)
        snap = self._snap
        if snap is None:
            circles = self._circles0.copy()
            circles[:, :2] = centres
            snap = Snapshot(
                time=t0, circles=circles, segments=segments, shift=shift, _base=self._poly0
            )
            self._snap = snap
        return snap

    def grid_shapes(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The unmodelled obstacles at time t in grid units, as the ray caster reads them.

        Args:
            t: Time [s].

        Returns:
            Circles (k, 3) as (x, y, radius) and segments (m, 4) [cells].
        """
        cache = self._shapes(t)
        return cache[3], cache[2][2]

    def _shapes(
        self, t: float
    ) -> tuple[
        float,
        NDArray[np.float64],
        tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]],
        NDArray[np.float64],
    ]:
        # One set of shapes per instant: the laser, the IR sensors and the clearance share it; a
        # world whose obstacles all stand still has one for all time.  The Snapshot (in metres)
        # is built only when asked for: the sensors read the grid units alone.
        cache = self._cache
        if cache is not None and (cache[0] == t or self._static):
            return cache
        centres = self._centres0 + self._circle_moves.at(t)
        gc = self._grid_circles0.copy()
        if len(gc):
            gc[:, :2] = (centres - self._grid_origin) @ self._to_grid
        polygons = self._fixed_polygons or self._polygons(t)
        self._snap = None
        cache = self._cache = (t, centres, polygons, gc)
        return cache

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
        self._snap = None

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
