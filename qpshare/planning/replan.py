"""The deliberative layer that listens to the sensors: a navigation function that is replanned.

A :class:`Replanner` owns the obstacle layer (:class:`~qpshare.planning.costmap.Costmap`) and the
navigation function.  Each tick the simulator (or a chair) hands it the scans; it feeds the layer
and recomputes φ on the static grid plus the layer's occupied cells, with the unknown cells that
beams have shown free as free (:class:`~qpshare.planning.costmap.Costmap`), when

* a layer cell changed where it matters to the plan: it became occupied within the robot radius
  plus the margin of a reachable cell, or a cell the last plan treated as occupied was cleared,
  within ``watch`` of the chair; or
* the chair has made no progress on φ (less than ``progress``) for ``stall_time``; or
* there was no path and ``retry`` has passed (things may have moved away),

at most once per ``min_interval``.  When no known way reaches the goal but one would without the
layer cells that bodies seen moving marked in the last ``moving_hold`` (people, told by
:meth:`Replanner.note_moving`), φ is planned through those bodies: they walk on, and the obstacle
rows and the tracker keep the chair behind them.  When no known way reaches the goal even so, φ
is planned with the unknown cells no beam has seen yet taken as free, so that the chair goes to
look (its obstacle rows keep those cells as obstacles until they are seen).  When the goal cannot
be reached from the chair even so, :attr:`Replanner.no_path` is set and
:meth:`Replanner.evaluate` gives no gradient, so the chair stops pulling toward the goal and the
user can still drive.
"""

from __future__ import annotations

import math
import time as _time
from collections import deque
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qpshare.control.scan import Scan
from qpshare.errors import GoalError
from qpshare.planning.costmap import Costmap
from qpshare.planning.grid import OccupancyGrid
from qpshare.planning.navigation import DEFAULT_MARGIN, NavigationFunction

__all__ = ["Replanner"]


REPLAN_TIMES_KEPT = 1024
"""How many of the latest replans' wall times :attr:`Replanner.replan_times` keeps."""


class Replanner:
    """A navigation function on the static grid plus a sensed obstacle layer, replanned on change.

    Args:
        grid: The static map.
        goal: Goal position (x, y) [m].
        robot_radius: The chair's radius [m].
        margin: Clearance kept beyond the radius [m].
        costmap: The obstacle layer; a fresh one over ``grid`` by default.
        nav: The navigation function of the static grid, if already built.
        reach: Distance from q within which static and layer squares become obstacle points [m].
        watch: Layer changes within this distance of q can trigger a replan [m].
        stall_time: No progress on φ for this long triggers a replan [s].
        progress: Decrease of φ that counts as progress [m].
        min_interval: Least time between two replans [s].
        retry: Time between attempts while there is no path [s].
        moving_hold: A layer cell that a body seen moving marked (:meth:`note_moving`) counts as
            that body's for this long [s]: when only such cells close the known way, φ is
            planned through them.
        clearance_weight: As for :class:`~qpshare.planning.navigation.NavigationFunction`.
        clearance_distance: As for :class:`~qpshare.planning.navigation.NavigationFunction`.

    Raises:
        GoalError: The goal is outside the map or inside a grown obstacle of the static map.
    """

    def __init__(
        self,
        grid: OccupancyGrid,
        goal: tuple[float, float] | ArrayLike,
        *,
        robot_radius: float,
        margin: float = DEFAULT_MARGIN,
        costmap: Costmap | None = None,
        nav: NavigationFunction | None = None,
        reach: float = 0.9,
        watch: float = 3.0,
        stall_time: float = 4.0,
        progress: float = 0.1,
        min_interval: float = 1.0,
        retry: float = 3.0,
        moving_hold: float = 3.0,
        clearance_weight: float = 0.0,
        clearance_distance: float = 1.0,
    ) -> None:
        self._grid = grid
        self._kw = {
            "robot_radius": float(robot_radius),
            "margin": float(margin),
            "clearance_weight": float(clearance_weight),
            "clearance_distance": float(clearance_distance),
        }
        self._static_nav = nav or NavigationFunction(grid, goal, **self._kw)  # type: ignore[arg-type]
        self._goal = self._static_nav.goal
        self.costmap = costmap if costmap is not None else Costmap(grid)
        self.reach = float(reach)
        self.watch = float(watch)
        self.stall_time = float(stall_time)
        self.progress = float(progress)
        self.min_interval = float(min_interval)
        self.retry = float(retry)
        if not (math.isfinite(moving_hold) and moving_hold >= 0.0):
            raise ValueError(f"moving_hold: expected a finite time >= 0 [s], got {moving_hold!r}")
        self.moving_hold = float(moving_hold)
        grow = self._kw["robot_radius"] + self._kw["margin"]
        self._grow_cells = int(math.ceil(grow / grid.resolution))
        self.reset()

    def reset(self) -> None:
        """Back to the static plan with an empty layer (a new episode)."""
        self.costmap.clear()
        self._nav: NavigationFunction | None = self._static_nav
        self._planned = np.zeros(self._grid.shape, dtype=bool)
        self._last_replan = -math.inf
        self._best = (math.inf, 0.0)
        self._pending = False
        self._at: tuple[float, float, NavigationFunction, float, NDArray[np.float64]] | None = None
        self.no_path = False
        self.replans = 0
        # wall time of each of the last REPLAN_TIMES_KEPT replans [s]: bounded, so that an
        # episode of any length keeps a bounded record (``replans`` counts them all)
        self.replan_times: deque[float] = deque(maxlen=REPLAN_TIMES_KEPT)

    @property
    def nav(self) -> NavigationFunction | None:
        """The navigation function in use; None when no path remains."""
        return self._nav

    @property
    def goal(self) -> tuple[float, float]:
        """Goal position (x, y) [m]."""
        return self._goal

    def update(self, scans: Sequence[Scan], q: ArrayLike, time: float) -> bool:
        """Feed the layer with this tick's scans and replan when needed.

        Args:
            scans: The scans of this tick.
            q: The controlled point [m].
            time: Time [s].

        Returns:
            Whether φ was recomputed this tick.
        """
        p = np.asarray(q, dtype=float).reshape(2)
        self.costmap.update(scans, time)
        became, left = self.costmap.take_changes()
        if self._matters(became, left, p):
            self._pending = True
        phi = math.nan
        if self._nav is not None:
            phi = self._evaluate_at(self._nav, float(p[0]), float(p[1]))[0]
            best, since = self._best
            if phi < best - self.progress:
                self._best = (phi, time)
            elif time - since >= self.stall_time:
                self._pending = True
        elif time - self._last_replan >= self.retry:
            self._pending = True
        if self._pending and time - self._last_replan >= self.min_interval:
            self.replan(p, time)
            return True
        return False

    def _matters(
        self, became: NDArray[np.int64], left: NDArray[np.int64], q: NDArray[np.float64]
    ) -> bool:
        """Whether a layer change near the chair touches the plan."""
        if not (len(became) or len(left)):
            return False
        if (len(became) and became[0] < 0) or (len(left) and left[0] < 0):
            return True
        grid = self._grid
        rows, cols = grid.shape
        k = self._grow_cells
        reach = self._nav.reachable if self._nav is not None else None
        for cells, cleared in ((became, False), (left, True)):
            if not len(cells):
                continue
            rc = np.stack([cells // cols, cells % cols], axis=1)
            near = np.hypot(*(grid.cell_to_world(rc) - q).T) <= self.watch
            for r, c in rc[near]:
                if cleared:
                    if self._planned[r, c]:
                        return True
                elif (
                    reach is None
                    or reach[
                        max(r - k, 0) : min(r + k + 1, rows), max(c - k, 0) : min(c + k + 1, cols)
                    ].any()
                ):
                    return True
        return False

    def replan(self, q: ArrayLike, time: float) -> None:
        """Recompute φ on the static grid plus the layer's occupied cells now.

        Args:
            q: The controlled point [m].
            time: Time [s].
        """
        t0 = _time.perf_counter()
        p = np.asarray(q, dtype=float).reshape(2)
        layer = self.costmap.occupied()
        self._planned = layer
        self._last_replan = time
        self._pending = False
        self.replans += 1
        nav: NavigationFunction | None = None
        base = self._nav if self._nav is not None else self._static_nav
        # cells added and cleared (returns, fading returns, unknown cells seen free) are
        # repaired around the changes, equal to a rebuild on the static grid plus the layer
        nav = self._plan(base, self.costmap.static | layer, p)
        if nav is None:
            nav = self._past_moving(base, layer, p, time)
        if nav is None and self.costmap.unseen.any():
            nav = self._through_unseen(base, layer, p)
        self._nav = nav
        self.no_path = nav is None
        if nav is not None:
            self._best = (self._evaluate_at(nav, float(p[0]), float(p[1]))[0], time)
        self.replan_times.append(_time.perf_counter() - t0)

    def _past_moving(
        self,
        base: NavigationFunction,
        layer: NDArray[np.bool_],
        q: NDArray[np.float64],
        time: float,
    ) -> NavigationFunction | None:
        """φ with the layer cells of bodies seen moving left out, when nothing known reaches.

        A person walking ahead in a corridor, and the cells they have just left, close it to
        the planner while they are there; they walk on, and the rows and the tracker keep the
        chair behind them, so the way through them is the way to take (not a detour through
        unseen space, nor a stop).
        """
        moved = layer & self.costmap.marked(time - self.moving_hold)
        if not moved.any():
            return None
        return self._plan(base, self.costmap.static | (layer & ~moved), q)

    def note_moving(self, points: ArrayLike, time: float) -> None:
        """Tell the layer which returns came from bodies seen moving (:meth:`Costmap.mark_moving`).

        Args:
            points: World points (k, 2) of the returns of moving bodies [m].
            time: Time they were seen [s].
        """
        self.costmap.mark_moving(points, time)

    def _through_unseen(
        self, base: NavigationFunction, layer: NDArray[np.bool_], q: NDArray[np.float64]
    ) -> NavigationFunction | None:
        """φ with the unknown cells no beam has seen yet taken as free, when nothing known reaches.

        The only way may run through cells the map leaves unknown that no beam has crossed: the
        chair heads there so that its sensors can look.  The obstacle rows still hold those cells
        as obstacles until beams show them free (:meth:`Costmap.squares`), so the chair never
        enters one unseen; the next replan sees what they showed.
        """
        return self._plan(base, (self.costmap.static & ~self.costmap.unseen) | layer, q)

    def _plan(
        self, base: NavigationFunction, occupied: NDArray[np.bool_], q: NDArray[np.float64]
    ) -> NavigationFunction | None:
        """φ of ``base`` with these cells occupied, if its goal stays free and it reaches q."""
        try:
            nav = base.with_occupied(occupied)
        except GoalError:
            return None
        return nav if self._reaches(nav, q) else None

    def _reaches(self, nav: NavigationFunction, q: NDArray[np.float64]) -> bool:
        """Whether q is on the plan or within the grown margin of a reachable cell."""
        grid = self._grid
        r, c = (int(v) for v in grid.world_to_cell(q))
        rows, cols = grid.shape
        k = self._grow_cells + 1
        window = nav.reachable[
            max(r - k, 0) : min(r + k + 1, rows), max(c - k, 0) : min(c + k + 1, cols)
        ]
        return bool(window.any())

    def _evaluate_at(
        self, nav: NavigationFunction, x: float, y: float
    ) -> tuple[float, NDArray[np.float64]]:
        """φ and ∇φ of nav at (x, y) [m], kept for :meth:`evaluate` at the same point."""
        phi, grad = nav.evaluate_point(x, y)
        self._at = (x, y, nav, float(phi), grad)
        return float(phi), grad

    def evaluate(self, q: ArrayLike) -> tuple[float, NDArray[np.float64] | None]:
        """φ and ∇φ at q, or (nan, None) when no path remains."""
        if self._nav is None:
            return math.nan, None
        p = np.asarray(q, dtype=float).reshape(2)
        x, y = float(p[0]), float(p[1])
        at, self._at = self._at, None
        # the tick's update evaluated φ at the same q on the same plan: hand that on, once
        if at is not None and at[0] == x and at[1] == y and at[2] is self._nav:
            return at[3], at[4]
        phi, grad = self._nav.evaluate_point(x, y)
        return phi, grad

    def obstacle_points(self, q: ArrayLike) -> NDArray[np.float64]:
        """The points of the obstacle rows near q (see :meth:`Costmap.obstacle_points`)."""
        return self.costmap.obstacle_points(q, self.reach)

    def squares(self, q: ArrayLike) -> NDArray[np.float64]:
        """The static and layer squares near q (see :meth:`Costmap.squares`)."""
        return self.costmap.squares(q, self.reach)
