"""Benchmark of replanning: repairing φ after a local change near the plan, against a rebuild.

:func:`bench_replan` loads a map (``nav2_warehouse`` by default, 1.68 Mcells), plans from a start
to a goal and changes the occupied cells on the plan ahead of the start: a disc of new occupied
cells appears (``"added"``), or one that was there is cleared (``"cleared"``, a fading return),
or moves by its radius (``"moved"``: cleared and added at once).  It times, in the same run,
:meth:`~qpshare.planning.navigation.NavigationFunction.with_occupied` (the repair), a full
rebuild of the navigation function on the changed grid, and scipy's csgraph Dijkstra on the
changed grid grown by the same radius (graph construction included), and checks the repair
against the rebuild.  :func:`bench_build` times
a full build on a random 2000 x 2000 grid, :func:`bench_build_parts` its parts before and after
the planner geometry change in the same run.
"""

from __future__ import annotations

import statistics
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csgraph

from qpshare.apps.bench.cases import random_rect_grid
from qpshare.apps.bench.timing import time_call
from qpshare.errors import GoalError
from qpshare.planning import _cost, _edt, _repair, _wavefront
from qpshare.planning.grid import OccupancyGrid
from qpshare.planning.mapfile import load_map
from qpshare.planning.navigation import DEFAULT_MARGIN, NavigationFunction
from qpshare.reference import grid_graph
from qpshare.sim.scenarios import resolve_shared_map

__all__ = ["ReplanBenchmark", "bench_build", "bench_build_parts", "bench_replan", "report"]


@dataclass(frozen=True)
class ReplanBenchmark:
    """Result of :func:`bench_replan`; times in seconds, one entry per change."""

    map_name: str
    cells: int
    clearance_weight: float
    change: str
    repair_times: list[float]
    rebuild_times: list[float]
    scipy_times: list[float]
    shadow_cells: list[int]
    errors: list[float]
    """Largest relative difference of φ on the plan between the repair and the rebuild."""

    def report(self) -> str:
        """A few lines for the terminal."""
        med = statistics.median
        cost = (
            f"clearance cost weight {self.clearance_weight:g}"
            if self.clearance_weight > 0.0
            else "no clearance cost"
        )
        what = {
            "added": "one new obstacle on the plan",
            "cleared": "one obstacle on the plan cleared",
            "moved": "one obstacle on the plan moved by its radius",
        }[self.change]
        ratio = med([b / a for a, b in zip(self.repair_times, self.rebuild_times, strict=True)])
        return (
            f"replanning after {what}, {self.map_name} "
            f"({self.cells / 1e6:.2f} Mcells), {cost}, {len(self.repair_times)} changes\n"
            f"  repair (with_occupied)    : median {med(self.repair_times) * 1e3:.1f} ms, "
            f"max {max(self.repair_times) * 1e3:.1f} ms (target <= 30 ms)\n"
            f"  full rebuild              : median {med(self.rebuild_times) * 1e3:.1f} ms "
            f"(median {ratio:.1f}x the repair)\n"
            f"  scipy csgraph 8-connected : median {med(self.scipy_times) * 1e3:.1f} ms "
            f"(graph + Dijkstra)\n"
            f"  values changed            : median {med(self.shadow_cells):.0f}; repair against "
            f"rebuild on the plan: max {max(self.errors):.1e} relative"
        )


def _disc(shape: tuple[int, int], cell: np.ndarray, radius_cells: float) -> np.ndarray:
    rows, cols = np.ogrid[: shape[0], : shape[1]]
    out: np.ndarray = (rows - cell[0]) ** 2 + (cols - cell[1]) ** 2 <= radius_cells**2
    return out


def bench_replan(
    map_name: str = "nav2_warehouse/warehouse.yaml",
    changes: int = 5,
    obstacle_radius: float = 0.3,
    ahead: float = 3.0,
    seed: int = 0,
    clearance_weight: float = 0.0,
    clearance_distance: float = 0.8,
    change: str = "added",
) -> ReplanBenchmark:
    """Time the repair of φ after a local change near the plan against rebuilding it.

    Args:
        map_name: A map YAML file among the shared maps.
        changes: Start/goal pairs, one new obstacle each.
        obstacle_radius: Radius of the new obstacle [m].
        ahead: Distance along the plan from the start at which it appears [m].
        seed: Seed of the pairs.
        clearance_weight: Clearance cost of φ (the scenarios use 2); 0 for the path length.
        clearance_distance: Clearance at which the cost vanishes [m].
        change: ``"added"`` (a new obstacle), ``"cleared"`` (the obstacle was there, repaired
            into, and goes) or ``"moved"`` (it was there and moves by its radius, away from the
            start along the plan's direction).

    Returns:
        The measured times.
    """
    grid = load_map(resolve_shared_map(map_name))
    rng = np.random.default_rng(seed)
    radius = 0.35
    grow = radius + DEFAULT_MARGIN
    free = np.argwhere(grid.distance_to_boxes() > grow + 0.2)
    repair: list[float] = []
    rebuild: list[float] = []
    scipy_t: list[float] = []
    shadow: list[int] = []
    errors: list[float] = []
    if change not in ("added", "cleared", "moved"):
        raise ValueError(f"change: expected 'added', 'cleared' or 'moved', got {change!r}")
    while len(repair) < changes:
        a, b = grid.cell_to_world(free[rng.integers(len(free), size=2)])
        if np.hypot(*(a - b)) < 3.0 * ahead:
            continue
        kw = {
            "robot_radius": radius,
            "margin": DEFAULT_MARGIN,
            "clearance_weight": clearance_weight,
            "clearance_distance": clearance_distance,
        }
        nav = NavigationFunction(grid, b, **kw)  # type: ignore[arg-type]
        if not nav.is_reachable(a):
            continue
        route = nav.descend(a, max_steps=400_000)
        steps = np.cumsum(np.hypot(*np.diff(route, axis=0).T))
        k = int(np.searchsorted(steps, ahead))
        if k >= len(route) - 1:
            continue
        cell = grid.world_to_cell(route[k])
        disc = _disc(grid.shape, cell, obstacle_radius / grid.resolution)
        static = nav.occupied
        try:
            if change == "added":
                before, after = nav, static | disc
            else:
                before = nav.with_occupied(static | disc)
                after = static
                if change == "moved":
                    k2 = int(np.searchsorted(steps, ahead + obstacle_radius))
                    moved = grid.world_to_cell(route[min(k2, len(route) - 1)])
                    after = static | _disc(grid.shape, moved, obstacle_radius / grid.resolution)
            times = _one_change(grid, before, b, after, kw)
        except GoalError:  # the obstacle blocks the goal itself
            continue
        for store, value in zip((repair, rebuild, scipy_t, shadow, errors), times, strict=True):
            store.append(value)  # type: ignore[attr-defined]
    return ReplanBenchmark(
        map_name,
        grid.shape[0] * grid.shape[1],
        clearance_weight,
        change,
        repair,
        rebuild,
        scipy_t,
        shadow,
        errors,
    )


def _one_change(
    grid: OccupancyGrid,
    nav: NavigationFunction,
    goal: np.ndarray,
    occ: np.ndarray,
    kw: dict[str, float],
) -> tuple[float, float, float, int, float]:
    """(repair, rebuild, scipy) times [s], the values the repair changed and its error."""
    out = nav.with_occupied(occ)
    repair = min(time_call(lambda: nav.with_occupied(occ), 3))
    changed = OccupancyGrid(occ, resolution=grid.resolution, origin=grid.origin)
    rebuild = min(
        time_call(
            lambda: NavigationFunction(changed, goal, **kw),  # type: ignore[arg-type]
            2,
        )
    )
    ref = NavigationFunction(changed, goal, **kw)  # type: ignore[arg-type]
    on = ref.reachable
    if not np.array_equal(out.reachable, on):
        raise AssertionError("the repair's reachable cells are not the rebuild's")
    scale = np.maximum(np.abs(ref.values[on]), 1e-300)
    error = float(np.max(np.abs(out.values[on] - ref.values[on]) / scale, initial=0.0))
    goal_cell = grid.world_to_cell(goal)
    source = int(goal_cell[0] * grid.shape[1] + goal_cell[1])
    blocked = out.blocked
    cost = out._cost if kw["clearance_weight"] > 0.0 else None
    scipy = min(
        time_call(
            lambda: csgraph.dijkstra(grid_graph(blocked, cost), directed=False, indices=source), 1
        )
    )
    return repair, rebuild, scipy, int(np.count_nonzero(out.values != nav.values)), error


def bench_build(size: int = 2000, repeats: int = 3, seed: int = 0) -> list[float]:
    """Times of full navigation-function builds on a random ``size`` x ``size`` grid [s]."""
    rng = np.random.default_rng(seed)
    grid = random_rect_grid(size, rng)
    free = np.argwhere(grid.distance_to_boxes() > 0.4)
    goal = grid.cell_to_world(free[rng.integers(len(free))])
    NavigationFunction(grid, goal, robot_radius=0.35, margin=DEFAULT_MARGIN)
    return time_call(
        lambda: NavigationFunction(grid, goal, robot_radius=0.35, margin=DEFAULT_MARGIN), repeats
    )


def bench_build_parts(size: int = 2000, seed: int = 0) -> dict[str, float]:
    """Median times [s] of the parts of a build, old and new, on the same grid in the same run.

    ``edt_centres`` and ``penalty_dijkstra`` are what a build used before the planner geometry
    change, ``penalty_feature_transform`` the full transform the penalty replaced; a build now
    runs ``edt_boxes``, ``geometry_clearance_cost`` (distance, blocked cells and cost in one
    pass), ``eikonal`` and ``penalty_runs`` (the penalty over the runs of cells off the plan).
    """
    rng = np.random.default_rng(seed)
    grid = random_rect_grid(size, rng)
    blocked = np.ascontiguousarray(grid.blocked())
    dist = np.sqrt(_edt.squared_box_edt(blocked)) * grid.resolution
    passable = dist > 0.37
    free = np.argwhere(passable)
    goal = free[rng.integers(len(free))]
    source = np.array([goal[0] * size + goal[1]], dtype=np.int64)
    cost = np.ones(grid.shape)

    def march() -> np.ndarray:
        phi = np.full(grid.shape, np.inf)
        phi[goal[0], goal[1]] = 0.0
        _wavefront.eikonal(passable, cost, phi, source)
        return phi

    phi = march()
    reach = np.isfinite(phi)
    outside = ~reach
    frontier = np.flatnonzero(reach & _repair.touches(outside))
    penalty = np.full(grid.shape, float(phi[reach].max()) + 1.0)

    def dijkstra() -> None:
        _wavefront.dijkstra(outside, penalty, phi.copy(), frontier, True)

    sq = _edt.squared_box_edt(blocked)
    parts: dict[str, Callable[[], object]] = {
        "edt_centres": lambda: _edt.squared_edt(blocked),
        "edt_boxes": lambda: _edt.squared_box_edt(blocked),
        "geometry_clearance_cost": lambda: _cost.geometry(sq.copy(), 0.05, 0.37, 0.37, 2.0, 0.8),
        "eikonal": march,
        "penalty_dijkstra": dijkstra,
        "penalty_feature_transform": lambda: _edt.nearest_feature(reach),
        "penalty_runs": lambda: _edt.extend_from_nearest(reach, phi.copy(), 1e4),
    }
    out = {}
    for name, fn in parts.items():
        fn()
        out[name] = statistics.median(time_call(fn, 3))
    return out


def report() -> str:
    """What ``qpshare bench replan`` prints: the replanning benchmark, the full build, its parts."""
    times = bench_build()
    lines = [
        bench_replan().report(),
        bench_replan(clearance_weight=2.0).report(),
        bench_replan(clearance_weight=2.0, change="cleared").report(),
        bench_replan(clearance_weight=2.0, change="moved").report(),
        f"full build at 2000 x 2000: median {statistics.median(times):.3f} s (target <= 0.25 s)",
    ]
    lines += [
        f"  part {name:26s}: median {value:.3f} s" for name, value in bench_build_parts().items()
    ]
    return "\n".join(lines)
