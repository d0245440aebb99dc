"""What a map holds, for picking a start and a goal on it without computing by hand.

``qpshare map-info MAP.yaml`` prints the map's size, resolution, extents in metres, free area,
and a few goals spread over the largest region a chair of the given radius can move in (its
cells are connected, so a navigation function from any of them reaches every other).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from qpshare.errors import MapError
from qpshare.planning.grid import OccupancyGrid

__all__ = ["MapInfo", "map_info"]

_FOUR = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]])


@dataclass(frozen=True)
class MapInfo:
    """Facts about a map for a chair of some radius.

    Attributes:
        shape: (rows, cols) [cells].
        resolution: Cell edge [m].
        origin: World pose of the lower-left corner (x [m], y [m], yaw [rad]).
        extent: (x_min, x_max, y_min, y_max) of the map in the world [m].
        free_area: Area of the free cells [m²] (unknown cells are not free).
        region_area: Area of the largest region the chair's centre can move in [m²].
        regions: Number of separate such regions.
        robot_radius: Radius the obstacles were grown by [m].
        goals: Suggested goals (k, 2) [m], spread over the largest region, the roomiest first.
        clearance: Distance of each suggested goal to the nearest obstacle [m].
    """

    shape: tuple[int, int]
    resolution: float
    origin: tuple[float, float, float]
    extent: tuple[float, float, float, float]
    free_area: float
    region_area: float
    regions: int
    robot_radius: float
    goals: NDArray[np.float64]
    clearance: NDArray[np.float64]

    def report(self) -> str:
        """The facts as lines of text."""
        x0, x1, y0, y1 = self.extent
        rows, cols = self.shape
        lines = [
            f"size:       {cols} x {rows} cells at {self.resolution:g} m "
            f"({cols * self.resolution:.2f} m x {rows * self.resolution:.2f} m)",
            f"extent:     x {x0:.2f} .. {x1:.2f} m, y {y0:.2f} .. {y1:.2f} m",
            f"origin:     ({self.origin[0]:g}, {self.origin[1]:g}) m, yaw {self.origin[2]:g} rad",
            f"free area:  {self.free_area:.2f} m²",
            f"reachable:  {self.region_area:.2f} m² in the largest of {self.regions} region(s) "
            f"for a chair of radius {self.robot_radius:g} m",
            "suggested goals (reachable from one another), x y [m] and clearance [m]:",
        ]
        lines += [
            f"  {g[0]:8.2f} {g[1]:8.2f}   {c:.2f}"
            for g, c in zip(self.goals, self.clearance, strict=True)
        ]
        return "\n".join(lines)


def map_info(grid: OccupancyGrid, robot_radius: float = 0.35, goals: int = 5) -> MapInfo:
    """Size, extents, free area and suggested goals of a map.

    The suggested goals lie in the largest 4-connected region of cells farther than
    ``robot_radius`` from every occupied or unknown cell: the first is its roomiest cell, each
    next the candidate farthest from those already chosen, among the cells with at least
    15 cm more room than the radius where there are such.

    Args:
        grid: The map.
        robot_radius: Chair radius [m].
        goals: How many goals to suggest.

    Returns:
        The facts.

    Raises:
        MapError: No cell of the map has room for the chair.
        ValueError: A negative radius or goal count.
    """
    if not robot_radius >= 0.0:
        raise ValueError(f"robot_radius: expected a number >= 0 m, got {robot_radius}")
    if goals < 0:
        raise ValueError(f"goals: expected a count >= 0, got {goals}")
    res = grid.resolution
    distance = grid.distance_to_obstacles(True)
    room = distance > robot_radius + 1e-9 * res
    labels, count = ndimage.label(room, structure=_FOUR)
    if count == 0:
        raise MapError(f"no cell of the map has room for a chair of radius {robot_radius} m")
    sizes = np.bincount(labels.ravel())[1:]
    region = labels == int(np.argmax(sizes)) + 1
    roomy = region & (distance >= robot_radius + 0.15)
    cells = np.argwhere(roomy if roomy.any() else region)
    step = max(1, len(cells) // 20000)
    cells = cells[::step]
    pts = grid.cell_to_world(cells)
    chosen = [int(np.argmax(distance[cells[:, 0], cells[:, 1]]))]
    nearest = np.hypot(*(pts - pts[chosen[0]]).T)
    while len(chosen) < min(goals, len(cells)):
        i = int(np.argmax(nearest))
        if nearest[i] <= 0.0:
            break
        chosen.append(i)
        nearest = np.minimum(nearest, np.hypot(*(pts - pts[i]).T))
    corners = grid.grid_to_world(
        np.array([[0.0, 0.0], [grid.shape[1], 0.0], [0.0, grid.shape[0]], grid.shape[::-1]])
    )
    sel = cells[chosen[:goals]]
    return MapInfo(
        shape=grid.shape,
        resolution=res,
        origin=grid.origin,
        extent=(
            float(corners[:, 0].min()),
            float(corners[:, 0].max()),
            float(corners[:, 1].min()),
            float(corners[:, 1].max()),
        ),
        free_area=float(grid.free.sum()) * res * res,
        region_area=float(region.sum()) * res * res,
        regions=int(count),
        robot_radius=float(robot_radius),
        goals=pts[chosen[:goals]].reshape(-1, 2),
        clearance=distance[sel[:, 0], sel[:, 1]].astype(float),
    )


def navfn_target(
    name: str | None, goal: tuple[float, float] | None
) -> tuple[OccupancyGrid, str, tuple[float, float]]:
    """The map, its name and the goal for ``qpshare navfn``.

    Args:
        name: A built-in map or scenario name (the scenario's map and goal), or a ROS map YAML
            file; None for ``paper_room``.
        goal: The goal [m]; the built-in scenario's when None.

    Returns:
        (grid, name, goal).

    Raises:
        MapError: The map file is invalid.
        GoalError: No goal was given with a map file (the message suggests some).
    """
    from pathlib import Path

    from qpshare.errors import GoalError
    from qpshare.planning.builtin_maps import BUILTIN_MAPS, builtin_map
    from qpshare.planning.mapfile import load_map
    from qpshare.sim.scenarios import BUILTIN_SCENARIOS, load_scenario

    key = name or "paper_room"
    if key in BUILTIN_SCENARIOS:
        scenario = load_scenario(key)
        grid, default = scenario.grid, scenario.goal
    elif key in BUILTIN_MAPS:
        grid, default = builtin_map(key), None
    else:
        grid, default, key = load_map(key), None, Path(key).stem
    chosen = goal or default
    if chosen is None:
        tips = ", ".join(f"{g[0]:.2f} {g[1]:.2f}" for g in map_info(grid, goals=3).goals)
        raise GoalError(f"--goal X Y is required with a map file (reachable goals: {tips})")
    return grid, key, (float(chosen[0]), float(chosen[1]))
