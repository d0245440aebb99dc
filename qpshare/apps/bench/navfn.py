"""The navigation function against scipy: distance transform and graph Dijkstra."""

from __future__ import annotations

import os
import statistics
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import csgraph

from qpshare.apps.bench.cases import random_rect_grid
from qpshare.apps.bench.timing import time_call
from qpshare.planning.navigation import NavigationFunction
from qpshare.reference import grid_graph

__all__ = ["NavfnBenchmark", "bench_navfn"]


@dataclass(frozen=True)
class NavfnBenchmark:
    """Result of :func:`bench_navfn`; times in seconds."""

    size: int
    robot_radius: float
    qpshare_times: list[float]
    scipy_times: list[float]
    load_average: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """The machine's 1, 5 and 15 minute load averages at the end of the run (times on a shared
    machine mean little without it)."""

    @property
    def qpshare_median(self) -> float:
        """Median build time of :class:`NavigationFunction` [s]."""
        return statistics.median(self.qpshare_times)

    @property
    def scipy_median(self) -> float:
        """Median time of building the csgraph graph and running its Dijkstra [s]."""
        return statistics.median(self.scipy_times)

    @property
    def ratio(self) -> float:
        """How many times faster qpshare is than the scipy baseline."""
        return self.scipy_median / self.qpshare_median

    def report(self) -> str:
        """A few lines for the terminal."""
        load = ", ".join(f"{x:.2f}" for x in self.load_average)
        return (
            f"navigation function on a {self.size} x {self.size} grid, radius "
            f"{self.robot_radius} m\n"
            f"  qpshare NavigationFunction : median {self.qpshare_median:.3f} s "
            f"over {len(self.qpshare_times)} builds (target <= 0.25 s)\n"
            f"  scipy csgraph 8-connected  : median {self.scipy_median:.3f} s "
            f"over {len(self.scipy_times)} builds (graph + Dijkstra)\n"
            f"  ratio scipy / qpshare      : {self.ratio:.1f}x (target >= 4x)\n"
            f"  load average 1/5/15 min    : {load}"
        )


def bench_navfn(
    size: int = 2000, repeats: int = 5, baseline_repeats: int = 3, seed: int = 0
) -> NavfnBenchmark:
    """Time the navigation function against scipy's csgraph Dijkstra on the same grid.

    Both compute shortest paths on the 8-connected grid grown by the robot radius; qpshare also
    inflates the grid and extends φ into the obstacles within its time.

    Args:
        size: Cells per side.
        repeats: Timed builds of the navigation function (after one untimed warm-up build).
        baseline_repeats: Timed runs of the scipy baseline.
        seed: Seed of the random grid and goal.

    Returns:
        The measured times.
    """
    rng = np.random.default_rng(seed)
    grid = random_rect_grid(size, rng)
    radius = 0.35
    grown = grid.inflate(radius)
    free = np.argwhere(grown.free)
    goal_cell = free[rng.integers(len(free))]
    goal = grid.cell_to_world(goal_cell)

    def ours() -> None:
        NavigationFunction(grid, goal, robot_radius=radius)

    blocked: NDArray[np.bool_] = grown.blocked()

    def theirs() -> None:
        graph = grid_graph(blocked)
        csgraph.dijkstra(graph, directed=False, indices=int(goal_cell[0] * size + goal_cell[1]))

    ours()
    ours_times = time_call(ours, repeats)
    theirs_times = time_call(theirs, baseline_repeats)
    return NavfnBenchmark(size, radius, ours_times, theirs_times, os.getloadavg())
