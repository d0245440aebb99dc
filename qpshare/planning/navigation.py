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
        blocked, cost, lo, hi = _cost.geometry_of_occupied(
            self._occupied,
            res,
            grow + 1e-9 * res,
            grow,
            weight,
            float(clearance_distance) if self._weighted else 1.0,
        )
        self._exact_distance: NDArray[np.float64] | None = None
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
            flat, per_row, phi, reach, top = _wavefront.eikonal_from_goal(
                blocked, cost, gr, gc, lo, hi, res
            )
        else:
            flat = np.full(grid.shape, np.inf)
            flat[gr, gc] = 0.0
            source = np.array([gr * cols + gc], dtype=np.int64)
            _wavefront.dijkstra(~blocked, cost, flat, source, False)
            reach = np.isfinite(flat)
            top = float(np.max(flat, where=reach, initial=0.0))
            per_row = 0
            phi = flat * res
            flat = flat.reshape(-1)
        self.metric = metric
        self._clearance = (float(clearance_weight), float(clearance_distance))
        self._cost = cost
        self._reachable = reach
        self._phi_max = top * res

        # Cells off the plan: the value of the nearest reachable cell plus a penalty per cell of
        # distance to it; stepping toward that cell lowers the distance by at least cos 22.5°
        # per cell, so with the penalty above twice every value each such cell has a lower
        # neighbour, and the field leads out.  Then everything in metres.
        _edt.extend_into(reach, flat, per_row, phi, 2.0 * (self._phi_max / res + 1.0), res)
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
        """φ with more occupied cells: :meth:`with_occupied` of these and the current ones.

        Args:
            occupied: Cells to treat as occupied from now on (rows, cols), in addition to the
                current ones.

        Returns:
            A new navigation function; this one is unchanged.

        Raises:
            GoalError: The goal cell is blocked now.
        """
        occ = np.asarray(occupied, dtype=bool)
        if occ.shape != self._grid.shape:
            raise ValueError(f"occupied: expected shape {self._grid.shape}, got {occ.shape}")
        return self.with_occupied(self._occupied | occ)

    def with_occupied(self, occupied: NDArray[np.bool_]) -> NavigationFunction:
        """φ on other occupied cells, added or cleared, repaired rather than rebuilt.

        The distance matters to φ only up to ``robot_radius + margin + clearance_distance``
        (beyond it a cell is free and its cost is 1), so the blocked cells and the cost are
        recomputed in a window of that reach around the changed cells, bit for bit what a
        rebuild gives.  The values are repaired through the grid in which only the new
        blocked cells and the dearer costs count: the cells made blocked or dearer and every
        reachable cell whose value was computed from them (their upwind shadow,
        :func:`~qpshare.planning._repair.shadow`) are marched again from the unchanged cells
        around them, and the cells that can no longer reach the goal get the off-plan penalty;
        then the decrease from the cells unblocked or made cheaper is propagated with the old
        values as upper bounds (:func:`~qpshare.planning._repair.lower`).  The time is
        proportional to the cells whose value changes, not to the map (:func:`_repair.repair`).

        The blocked and reachable cells and the cost are a rebuild's; φ on the reachable cells
        is a rebuild's to within 1e-9 relative (fast marching accepts a lower value only when it
        is lower by more than 1e-12 relative, so the order cells are marched in moves the last
        digits).  Off the plan, the values lead out to the plan as a rebuild's do, but are not
        a rebuild's: the cells that lost the goal get the nearest reachable value plus a penalty
        per cell of the repaired maximum, and the others keep theirs, which stay above their
        neighbours toward the plan since values only fall there.  :attr:`max_reachable_value`
        is an upper bound after a repair.  The 8-connected metric rebuilds.

        Args:
            occupied: Cells to treat as occupied from now on (rows, cols).

        Returns:
            A new navigation function (this one when nothing changed); this one is unchanged.

        Raises:
            GoalError: The goal cell is blocked now.
            ValueError: ``occupied`` has the wrong shape.
        """
        grid = self._grid
        occ = np.asarray(occupied, dtype=bool)
        if occ.shape != grid.shape:
            raise ValueError(f"occupied: expected shape {grid.shape}, got {occ.shape}")
        if np.array_equal(occ, self._occupied):
            return self
        weight, reach_d = self._clearance
        if self.metric != "eikonal":
            changed = OccupancyGrid(occ, resolution=grid.resolution, origin=grid.origin)
            return NavigationFunction(
                changed,
                self._goal,
                robot_radius=self._radius,
                margin=self._margin,
                clearance_weight=weight,
                clearance_distance=reach_d,
                metric=self.metric,
            )
        old = _repair.Repaired(self._blocked, self._cost, self._phi, self._reachable, self._phi_max)
        try:
            new = _repair.repair(
                self._occupied,
                occ,
                old,
                self._goal_cell,
                grid.resolution,
                self._radius + self._margin,
                weight if self._weighted else 0.0,
                reach_d if self._weighted else 1.0,
            )
        except GoalError as exc:
            raise GoalError(f"goal {self._goal}: {exc}") from None
        out = copy.copy(self)
        out._occupied = occ.copy()
        for array in new[:4]:
            array.setflags(write=False)
        out._exact_distance = None
        out._blocked = new.blocked
        out._cost = new.cost
        out._phi = new.values
        out._reachable = new.reachable
        out._phi_max = new.top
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

        Planning needs the distance only through :attr:`blocked` and the cost, so it is
        computed here on first use (the same bits as the planner's).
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
