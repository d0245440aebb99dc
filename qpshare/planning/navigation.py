"""The deliberative layer: an approximate navigation function by dynamic programming on a grid.

φ is the cost-to-go to the goal on the grid whose obstacles are grown by the chair's radius plus a
clearance margin, the cost per metre of path being 1 plus an optional clearance term.  The growth
is measured exactly from every cell centre to the nearest point of an occupied cell's square, the
body the world gives an occupied cell, so a cell is free exactly when the chair's disc plus the
margin fits there (:func:`~qpshare.planning._edt.squared_box_edt`).  Two metrics are offered: the
default ``"eikonal"`` solves ``|∇φ| = cost`` by fast marching, whose level sets are close to
Euclidean circles, so −∇φ points straight at the goal in open space; ``"8-connected"`` is exact
Dijkstra on the 8-connected grid (a diagonal step may not cut the corner of a grown obstacle, an
edge costs its length times the mean of its two cells' costs), whose gradient directions snap to
multiples of 22.5° near the optimal paths.  With the clearance term off, φ is the path length [m]
(first-order accurate for the eikonal metric, exact in the 8-connected one).  Cells that cannot
reach the goal (inside grown obstacles, or in another component) get the value of the nearest
reachable cell plus a penalty that outweighs every reachable value per cell of depth, so the field
leads out of obstacles.

The gradient at a continuous point is the bilinear blend of vectors at the four surrounding cell
centres.  A reachable cell's vector is the central difference of φ over its reachable neighbours
where that lies within 60° of the steepest discrete ascent, and the steepest discrete ascent
(away from the reachable neighbour with the steepest descent, which is strictly lower unless the
cell is the goal) otherwise.  Following −∇φ therefore walks down the plan, and because a
reachable cell never looks into an obstacle, the blended field near a wall never points into it.
Vectors of cells off the plan point toward it with unit slope, so the field is about 1 per metre
everywhere (with the clearance cost off).  The value blends only the reachable corners where
there are any, so the penalty does not leak onto the plan.
"""

from __future__ import annotations

import copy
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qpshare.errors import GoalError
from qpshare.planning import _cost, _edt, _field, _repair, _wavefront
from qpshare.planning.grid import OccupancyGrid

__all__ = ["DEFAULT_MARGIN", "NavigationFunction"]

DEFAULT_MARGIN = 0.02
"""Clearance [m] the plan keeps beyond the chair's radius from every occupied square: more than
the barrier clearance ``c_min`` of the coordinators on the mapping layer (``qp+map`` keeps half of
it), so the plan never leads where their rows forbid, and small enough that a door 10 cm wider
than the chair stays open on a 5 cm grid (its two middle cell centres have 2.5 cm to spare).
Range noise does not shrink the plan's passages: returns explained by the static map are replaced
by its exact geometry (:class:`~qpshare.planning.costmap.Costmap`)."""


class NavigationFunction:
    """Approximate navigation function φ on an occupancy grid, with a unique minimum at the goal.

    Args:
        grid: The nominal map.
        goal: Goal position (x, y) [m].
        robot_radius: Radius ρ of the chair's disc [m].
        margin: Clearance kept beyond ρ [m]; a cell is blocked when its centre lies within
            ``robot_radius + margin`` of an occupied square.
        clearance_weight: Extra cost per metre of path at zero clearance; 0 makes φ the path
            length.
        clearance_distance: Clearance [m] beyond which the clearance cost vanishes; the cost
            falls linearly from ``1 + clearance_weight`` at the grown obstacles to 1 there.
        unknown_as_obstacle: Treat unknown cells as obstacles.
        start: Optional start position (x, y) [m] that must be able to reach the goal.
        metric: ``"eikonal"`` (fast marching) or ``"8-connected"`` (graph Dijkstra).

    Raises:
        GoalError: The goal lies outside the map or inside a grown obstacle, or the start cannot
            reach it.
        ValueError: A parameter is negative or not finite.
    """

    def __init__(
        self,
        grid: OccupancyGrid,
        goal: tuple[float, float] | ArrayLike,
        *,
        robot_radius: float = 0.0,
        margin: float = 0.0,
        clearance_weight: float = 0.0,
        clearance_distance: float = 1.0,
        unknown_as_obstacle: bool = True,
        start: tuple[float, float] | ArrayLike | None = None,
        metric: str = "eikonal",
    ) -> None:
        if metric not in ("eikonal", "8-connected"):
            raise ValueError(f"metric: expected 'eikonal' or '8-connected', got {metric!r}")
        for name, value in (
            ("robot_radius", robot_radius),
            ("margin", margin),
            ("clearance_weight", clearance_weight),
            ("clearance_distance", clearance_distance),
        ):
            if not math.isfinite(float(value)) or float(value) < 0.0:
                raise ValueError(f"{name}: expected a finite non-negative number, got {value!r}")
        goal_xy = np.asarray(goal, dtype=float).reshape(-1)
        if goal_xy.shape != (2,) or not np.all(np.isfinite(goal_xy)):
            raise GoalError(f"goal: expected a finite point (x, y), got {goal!r}")
        self._grid = grid
        self._goal = (float(goal_xy[0]), float(goal_xy[1]))
        self._radius = float(robot_radius)
        self._margin = float(margin)
        res = grid.resolution

        goal_cell = grid.world_to_cell(goal_xy)
        if not grid.contains(goal_cell):
            raise GoalError(f"goal {self._goal} lies outside the map")
        self._occupied = grid.blocked(unknown_as_obstacle)
        grow = self._radius + self._margin
        self._weighted = bool(clearance_weight > 0.0 and clearance_distance > 0.0)
        weight = float(clearance_weight) if self._weighted else 0.0
        distance, blocked, cost = _cost.geometry(
            _edt.squared_box_edt(self._occupied),
            res,
            grow + 1e-9 * res,
            grow,
            weight,
            float(clearance_distance) if self._weighted else 1.0,
        )
        distance.setflags(write=False)
        self._distance = distance
        self._exact_distance: NDArray[np.float64] | None = distance
        gr, gc = int(goal_cell[0]), int(goal_cell[1])
        if blocked[gr, gc]:
            raise GoalError(
                f"goal {self._goal} lies inside an obstacle grown by the robot radius "
                f"{self._radius} m and the margin {self._margin} m"
            )
        self._blocked = blocked
        self._goal_cell = (gr, gc)

        _rows, cols = grid.shape
        reach: NDArray[np.bool_]
        if metric == "eikonal":
            phi, reach, top = _wavefront.eikonal_from_goal(blocked, cost, gr, gc)
        else:
            phi = np.full(grid.shape, np.inf)
            phi[gr, gc] = 0.0
            source = np.array([gr * cols + gc], dtype=np.int64)
            _wavefront.dijkstra(~blocked, cost, phi, source, False)
            reach = np.isfinite(phi)
            top = float(np.max(phi, where=reach, initial=0.0))
        self.metric = metric
        self._clearance = (float(clearance_weight), float(clearance_distance))
        self._cost = cost
        self._reachable = reach
        self._phi_max = top * res

        # Cells off the plan: the value of the nearest reachable cell plus a penalty per cell of
        # distance to it; stepping toward that cell lowers the distance by at least cos 22.5°
        # per cell, so with the penalty above twice every value each such cell has a lower
        # neighbour, and the field leads out.
        if not reach.all():
            _edt.extend_from_nearest(reach, phi, 2.0 * (self._phi_max / res + 1.0))
        phi *= res
        self._phi = phi
        self._phi.setflags(write=False)
        if start is not None:
            self.check_reachable(start)

    @property
    def grid(self) -> OccupancyGrid:
        """The nominal map the function was built on (its frame; see :attr:`occupied`)."""
        return self._grid

    @property
    def occupied(self) -> NDArray[np.bool_]:
        """Cells treated as occupied squares: the map's, and any added by :meth:`with_obstacles`."""
        return self._occupied

    def with_obstacles(self, occupied: NDArray[np.bool_]) -> NavigationFunction:
        """φ with more occupied cells, repaired rather than rebuilt; equal to a rebuild.

        Adding squares only lowers the distance to them, and the distance matters to φ only up
        to ``robot_radius + margin + clearance_distance`` (beyond it a cell is free and its cost
        is 1), so the distance, the blocked cells and the cost are recomputed in a window of that
        reach around the new cells, bit for bit what a rebuild gives there.  The cells newly
        blocked or made dearer, and every reachable cell whose value was computed from them
        (their upwind shadow, :func:`~qpshare.planning._repair.shadow`), are marched again from
        the unchanged cells around them, and the cells that can no longer reach the goal get the
        off-plan penalty.  The time is proportional to the shadow, not to the map.

        The blocked and reachable cells and the cost are a rebuild's; φ on the reachable cells
        is a rebuild's to within 1e-9 relative (fast marching accepts a lower value only when it
        is lower by more than 1e-12 relative, so the order cells are marched in moves the last
        digits).  Off the plan, the values are the nearest reachable value plus a penalty per
        cell, as in a rebuild, but from the cells that lost the goal outward, with the penalty
        of the repaired maximum.  The 8-connected metric rebuilds.

        Args:
            occupied: Cells to treat as occupied from now on (rows, cols), in addition to the
                current ones.

        Returns:
            A new navigation function; this one is unchanged.

        Raises:
            GoalError: The goal cell is blocked now.
        """
        grid = self._grid
        occ = np.asarray(occupied, dtype=bool)
        if occ.shape != grid.shape:
            raise ValueError(f"occupied: expected shape {grid.shape}, got {occ.shape}")
        added = occ & ~self._occupied
        if not added.any():
            return self
        merged = self._occupied | added
        weight, reach_d = self._clearance
        if self.metric != "eikonal":
            grown = OccupancyGrid(merged, resolution=grid.resolution, origin=grid.origin)
            return NavigationFunction(
                grown,
                self._goal,
                robot_radius=self._radius,
                margin=self._margin,
                clearance_weight=weight,
                clearance_distance=reach_d,
                metric=self.metric,
            )
        res = grid.resolution
        grow = self._radius + self._margin
        # A cell more than this many cells from every new square is farther from them than
        # the reach of the cost plus a cell: its blocked state and cost cannot change.
        k = int(math.ceil((grow + (reach_d if self._weighted else 0.0)) / res)) + 2
        rows, cols = grid.shape
        rr, cc = np.nonzero(added)
        r0, r1 = max(int(rr.min()) - k, 0), min(int(rr.max()) + k + 1, rows)
        c0, c1 = max(int(cc.min()) - k, 0), min(int(cc.max()) + k + 1, cols)
        distance = self._distance.copy()
        blocked = self._blocked.copy()
        cost = self._cost.copy() if self._weighted else self._cost
        # The window's own squares lie no nearer than all squares and include every new one,
        # so the smaller of the old distance and theirs is the new distance.
        changed = _cost.lower_window(
            distance[r0:r1, c0:c1],
            blocked[r0:r1, c0:c1],
            cost[r0:r1, c0:c1],
            _edt.squared_box_edt(np.ascontiguousarray(merged[r0:r1, c0:c1])),
            res,
            grow + 1e-9 * res,
            grow,
            weight if self._weighted else 0.0,
            reach_d if self._weighted else 1.0,
        )
        if blocked[self._goal_cell]:
            raise GoalError(f"goal {self._goal} is blocked by the new obstacles")
        w = c1 - c0
        seeds = (changed // w + r0) * cols + (changed % w + c0)
        t = self._phi.copy()  # in metres: every cost below is scaled by the resolution
        reach = self._reachable.copy()
        flat_t = t.reshape(-1)
        flat_reach = reach.reshape(-1)
        goal_index = self._goal_cell[0] * cols + self._goal_cell[1]  # 0 whatever its cost
        seeds = seeds[flat_reach[seeds] & (seeds != goal_index)].astype(np.int64)
        shade = _repair.shadow(t, reach, cost, seeds, res)
        redo = np.concatenate([seeds, shade])
        flat_reach[redo] = False
        flat_t[redo] = np.inf
        if len(redo):
            _repair.march(t, reach, blocked, cost, redo, res)
        done = np.isfinite(flat_t[redo])
        lost = redo[~done]
        flat_reach[redo] = done
        out = copy.copy(self)
        out._phi_max = max(self._phi_max, float(flat_t[redo[done]].max(initial=0.0)))
        if len(lost):
            _repair.penalise(t, lost, out._phi_max + res)
        out._occupied = merged
        distance.setflags(write=False)
        out._distance = distance
        out._exact_distance = None
        out._blocked = blocked
        out._cost = cost
        out._reachable = reach
        t.setflags(write=False)
        out._phi = t
        return out

    @property
    def goal(self) -> tuple[float, float]:
        """Goal position (x, y) [m]."""
        return self._goal

    @property
    def robot_radius(self) -> float:
        """Radius by which obstacles were grown [m]."""
        return self._radius

    @property
    def margin(self) -> float:
        """Clearance kept beyond the robot radius [m]."""
        return self._margin

    @property
    def distance(self) -> NDArray[np.float64]:
        """Distance from every cell centre to the nearest occupied square [m]; read-only.

        After :meth:`with_obstacles` the distance kept for planning is exact only where it
        matters to φ, so the exact one is computed here on first use.
        """
        if self._exact_distance is None:
            exact = np.sqrt(_edt.squared_box_edt(self._occupied)) * self._grid.resolution
            exact.setflags(write=False)
            self._exact_distance = exact
        return self._exact_distance

    @property
    def values(self) -> NDArray[np.float64]:
        """φ at every cell centre [m of weighted path]; read-only, finite everywhere."""
        return self._phi

    @property
    def reachable(self) -> NDArray[np.bool_]:
        """Cells from which the goal can be reached on the grown grid."""
        return self._reachable

    @property
    def blocked(self) -> NDArray[np.bool_]:
        """Cells within the robot radius plus the margin of an occupied square."""
        return self._blocked

    @property
    def max_reachable_value(self) -> float:
        """Largest φ over the reachable cells."""
        return self._phi_max

    def is_reachable(self, points: ArrayLike) -> NDArray[np.bool_]:
        """Whether the goal can be reached from world points.

        Args:
            points: World points (..., 2) [m].

        Returns:
            Boolean array (...); False outside the map.
        """
        cells = self._grid.world_to_cell(points)
        inside = self._grid.contains(cells)
        rows, cols = self._grid.shape
        r = np.clip(cells[..., 0], 0, rows - 1)
        c = np.clip(cells[..., 1], 0, cols - 1)
        out: NDArray[np.bool_] = inside & self._reachable[r, c]
        return out

    def check_reachable(self, start: tuple[float, float] | ArrayLike) -> None:
        """Raise unless the goal can be reached from a start position.

        Args:
            start: Start position (x, y) [m].

        Raises:
            GoalError: The start is outside the map, inside a grown obstacle, or in a part of
                the map that is not connected to the goal.
        """
        xy = np.asarray(start, dtype=float).reshape(-1)
        if xy.shape != (2,) or not np.all(np.isfinite(xy)):
            raise GoalError(f"start: expected a finite point (x, y), got {start!r}")
        if not bool(self.is_reachable(xy)):
            raise GoalError(
                f"goal {self._goal} cannot be reached from start {tuple(xy.tolist())} "
                f"with robot radius {self._radius} m"
            )

    def _evaluate(self, points: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        p = np.asarray(points, dtype=float)
        flat = p.reshape(-1, 2)
        if not np.all(np.isfinite(flat)):
            raise ValueError("points: every coordinate must be finite")
        g = np.ascontiguousarray(self._grid.world_to_grid(flat))
        val, grad = _field.interpolate_field(self._phi, self._reachable, g, self._grid.resolution)
        yaw = self._grid.origin[2]
        c, s = math.cos(yaw), math.sin(yaw)
        world = np.empty_like(grad)
        world[:, 0] = (c * grad[:, 0] - s * grad[:, 1]) / self._grid.resolution
        world[:, 1] = (s * grad[:, 0] + c * grad[:, 1]) / self._grid.resolution
        return val.reshape(p.shape[:-1]), world.reshape(p.shape)

    def evaluate_point(self, x: float, y: float) -> tuple[float, NDArray[np.float64]]:
        """φ and ∇φ at one point, without the array handling of :meth:`evaluate` (per tick).

        Args:
            x: World x [m].
            y: World y [m].

        Returns:
            (value, gradient (2,)).
        """
        gx, gy = self._grid.point_to_grid(x, y)
        val, gcol, grow = _field.field_at(self._phi, self._reachable, gx, gy, self._grid.resolution)
        yaw = self._grid.origin[2]
        res = self._grid.resolution
        if yaw == 0.0:
            return val, np.array([gcol / res, grow / res])
        c, s = math.cos(yaw), math.sin(yaw)
        return val, np.array([(c * gcol - s * grow) / res, (s * gcol + c * grow) / res])

    def evaluate(self, points: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """φ and ∇φ at world points in one pass (see :meth:`value` and :meth:`gradient`).

        Args:
            points: A point (2,) or points (..., 2) [m].

        Returns:
            (values, gradients).
        """
        return self._evaluate(points)

    def value(self, points: ArrayLike) -> NDArray[np.float64]:
        """φ at world points, interpolated bilinearly between cell centres.

        Args:
            points: A point (2,) or points (..., 2) [m].

        Returns:
            Values with the leading shape of ``points`` (a 0-d array for one point).
        """
        return self._evaluate(points)[0]

    def gradient(self, points: ArrayLike) -> NDArray[np.float64]:
        """∇φ at world points (the blended discrete steepest-ascent field) [per m].

        Args:
            points: A point (2,) or points (..., 2) [m].

        Returns:
            Gradients of the same shape as ``points``; zero only at the goal cell's centre.
        """
        return self._evaluate(points)[1]

    def descend(
        self, start: ArrayLike, *, step: float | None = None, max_steps: int = 100_000
    ) -> NDArray[np.float64]:
        """Follow −∇φ from a start point with fixed-length steps until the goal cell is reached.

        Args:
            start: Start position (x, y) [m].
            step: Step length [m]; half a cell by default.
            max_steps: Bound on the number of steps.

        Returns:
            The path (k, 2) [m], starting at ``start``; it ends in the goal cell unless the bound
            was hit.
        """
        h = 0.5 if step is None else float(step) / self._grid.resolution
        if not math.isfinite(h) or h <= 0.0:
            raise ValueError(f"step: expected a finite positive length [m], got {step!r}")
        q = np.asarray(start, dtype=float).reshape(2)
        g0 = np.ascontiguousarray(self._grid.world_to_grid(q))
        path = _field.descend(
            self._phi,
            self._reachable,
            g0,
            self._goal_cell[0],
            self._goal_cell[1],
            h,
            max_steps,
            self._grid.resolution,
        )
        return self._grid.grid_to_world(path)
