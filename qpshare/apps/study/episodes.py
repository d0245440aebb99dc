"""The episodes of the comparison study: seeded geometry, shared by every user and coordinator.

An *episode* is a map family and an index: from them a seed fixes the start, the goal, the
unmodelled obstacles (static ones near the planned path, and with probability 0.5 a person who
walks across it) and the sensor noise.  Every user model and every coordinator drive the same
episode, so the comparison is paired.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from qpshare.control.chair import ChairParams
from qpshare.errors import GoalError, QPShareError
from qpshare.planning.builtin_maps import builtin_map
from qpshare.planning.grid import OccupancyGrid
from qpshare.planning.mapfile import load_map
from qpshare.planning.navigation import NavigationFunction
from qpshare.sim.scenarios import resolve_shared_map
from qpshare.sim.simulator import DEFAULT_STALL_TIME

__all__ = [
    "FAMILIES",
    "STALL_TIME",
    "STUDY_COORDINATORS",
    "USERS",
    "EpisodePlan",
    "episode_route_length",
    "episode_solvable",
    "plan_episode",
    "solvable",
    "user_spec",
]

FAMILIES: dict[str, str] = {
    "room": "paper_room",
    "corridor": "corridor_doorway",
    "willow": "shared:willow_full_navtut/willow-full.yaml",
    "mit31": "shared:mit_building_31/building_31.yaml",
}
"""Map families: two built-in maps and two real ones."""

USERS = ("autonomous", "consistent", "deviating", "careless", "noisy", "tremor")
STUDY_COORDINATORS = (
    "paper",
    "qp-paper",
    "qp-limits",
    "qp-barrier",
    "qp-nomap",
    "paper+map",
    "qp",
)
"""The old four (the paper's heuristic and three QPs without the mapping layer), ``qp-nomap``
(the default's rows without the layer), ``paper+map`` and the default ``qp`` (= ``qp+map``)."""
_NAV = {"clearance_weight": 2.0, "clearance_distance": 0.8}
STALL_TIME = DEFAULT_STALL_TIME
"""An episode in which q moves less than 5 cm in this long ends as "stalled" (a deadlock)."""


@lru_cache(maxsize=8)
def _grid(family: str) -> OccupancyGrid:
    source = FAMILIES[family]
    if source.startswith("shared:"):
        return load_map(resolve_shared_map(source.removeprefix("shared:")))
    return builtin_map(source)


@lru_cache(maxsize=8)
def _start_cells(family: str, margin: float) -> NDArray[np.float64]:
    grid = _grid(family)
    clear = grid.distance_to_obstacles() > margin
    pts = grid.cell_to_world(np.argwhere(clear))
    if family == "corridor":
        pts = pts[(pts[:, 0] < 3.0)]
    return pts


@dataclass(frozen=True)
class EpisodePlan:
    """The geometry of one episode, shared by every user and coordinator that drive it.

    Attributes:
        family: Map family.
        episode: Index within the family.
        seed: Seed of everything random in the episode.
        spec: Scenario mapping (map, start, goal, obstacles, duration) without user or
            coordinator.
        path: The planned path of q without obstacles (k, 2) [m].
    """

    family: str
    episode: int
    seed: int
    spec: dict[str, Any]
    path: NDArray[np.float64]


def _episode_seed(family: str, episode: int, base_seed: int) -> int:
    tag = sum((i + 1) * ord(c) for i, c in enumerate(family))
    return int(np.random.SeedSequence([base_seed, tag, episode]).generate_state(1)[0])


def plan_episode(
    family: str, episode: int, base_seed: int = 0, chair: ChairParams | None = None
) -> EpisodePlan:
    """Draw the start, goal and obstacles of one episode.

    Args:
        family: One of :data:`FAMILIES`.
        episode: Index.
        base_seed: Seed of the whole study.
        chair: The chair (its radius and d).

    Returns:
        The episode.

    Raises:
        QPShareError: No start and goal could be drawn (the map has too little free space).
    """
    p = chair or ChairParams()
    seed = _episode_seed(family, episode, base_seed)
    rng = np.random.default_rng(seed)
    grid = _grid(family)
    starts = _start_cells(family, p.radius + 0.3)
    lo, hi = (4.0, 9.0) if family in ("room", "corridor") else (6.0, 16.0)
    for _ in range(200):
        q0 = starts[rng.integers(len(starts))]
        d = np.hypot(*(starts - q0).T)
        ok = (d >= lo) & (d <= hi)
        if family == "corridor":
            goals = _start_cells_room(grid, p.radius + 0.3)
            ok_goals = goals
        else:
            ok_goals = starts[ok]
        if len(ok_goals) == 0:
            continue
        goal = ok_goals[rng.integers(len(ok_goals))]
        try:
            nav = NavigationFunction(
                grid,
                goal,
                robot_radius=p.radius,
                start=q0,
                clearance_weight=_NAV["clearance_weight"],
                clearance_distance=_NAV["clearance_distance"],
            )
        except GoalError:
            continue
        path = nav.descend(q0, step=0.05)
        if len(path) > 40:
            break
    else:
        raise QPShareError(f"no reachable start and goal found for family '{family}'")
    heading = math.atan2(*(path[min(10, len(path) - 1)] - path[0])[::-1])
    axle = q0 - p.d * np.array([math.cos(heading), math.sin(heading)])
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])
    length = float(arc[-1])
    obstacles: list[dict[str, Any]] = []
    for _ in range(int(rng.integers(1, 4))):
        if length < 3.0:
            break
        s = rng.uniform(1.5, length - 1.5)
        i = int(np.searchsorted(arc, s))
        t = path[min(i + 5, len(path) - 1)] - path[max(i - 5, 0)]
        n = np.array([-t[1], t[0]]) / max(float(np.hypot(*t)), 1e-9)
        c = path[i] + rng.uniform(-0.5, 0.5) * n
        obstacles.append(
            {
                "circle": {
                    "center": [float(c[0]), float(c[1])],
                    "radius": float(rng.uniform(0.15, 0.35)),
                }
            }
        )
    if rng.random() < 0.5 and length > 3.0:
        s = rng.uniform(1.5, length - 1.0)
        i = int(np.searchsorted(arc, s))
        t = path[min(i + 5, len(path) - 1)] - path[max(i - 5, 0)]
        n = np.array([-t[1], t[0]]) / max(float(np.hypot(*t)), 1e-9)
        side = rng.choice([-1.0, 1.0])
        far = rng.uniform(1.2, 2.0)
        speed = rng.uniform(0.5, 1.0)
        c0 = path[i] + side * far * n
        walk = -2.0 * side * far * n
        start_time = max(0.0, s / p.v_max - far / speed + rng.uniform(-2.0, 2.0))
        obstacles.append(
            {
                "circle": {
                    "center": [float(c0[0]), float(c0[1])],
                    "radius": 0.25,
                    "waypoints": [[float(walk[0]), float(walk[1])]],
                    "speed": float(speed),
                    "start_time": float(start_time),
                }
            }
        )
    spec = {
        "name": f"{family}-{episode}",
        "map": FAMILIES[family],
        "start": [float(axle[0]), float(axle[1]), float(heading)],
        "goal": [float(goal[0]), float(goal[1])],
        "obstacles": obstacles,
        "navigation": dict(_NAV),
        "duration": float(round(2.5 * length / p.v_max + 20.0)),
        "seed": seed % (2**31),
    }
    return EpisodePlan(family, episode, seed % (2**31), spec, path)


def _start_cells_room(grid: OccupancyGrid, margin: float) -> NDArray[np.float64]:
    clear = grid.distance_to_obstacles() > margin
    pts = grid.cell_to_world(np.argwhere(clear))
    return pts[pts[:, 0] > 9.0]


def user_spec(user: str, plan: EpisodePlan) -> dict[str, Any]:
    """The user mapping of one user model on one episode (the same for every coordinator).

    Args:
        user: One of :data:`USERS`.
        plan: The episode.

    Returns:
        A scenario ``user`` mapping.
    """
    rng = np.random.default_rng([plan.seed, USERS.index(user)])
    start = float(rng.uniform(1.0, 4.0))
    consistent = {
        "type": "consistent",
        "start": start,
        "stop": start + float(rng.uniform(3.0, 8.0)),
        "angle": float(rng.uniform(-40.0, 40.0)),
        "gain": float(rng.uniform(0.5, 0.9)),
    }
    if user == "autonomous":
        return {"type": "autonomous"}
    if user == "consistent":
        return consistent
    if user == "noisy":
        return {**consistent, "noise": 0.3}
    if user == "tremor":
        return {**consistent, "tremor": {"amplitude": 0.4, "frequency": 5.0}}
    if user == "deviating":
        path = plan.path
        i = int(rng.integers(len(path) // 4, max(len(path) // 4 + 1, 3 * len(path) // 4)))
        t = path[min(i + 5, len(path) - 1)] - path[max(i - 5, 0)]
        n = np.array([-t[1], t[0]]) / max(float(np.hypot(*t)), 1e-9)
        target = path[i] + rng.choice([-1.0, 1.0]) * rng.uniform(1.0, 2.0) * n
        return {
            "type": "goal_directed",
            "target": [float(target[0]), float(target[1])],
            "start": start,
            "stop": start + 12.0,
            "let_go_radius": 0.5,
        }
    if user == "careless":
        obstacles = plan.spec["obstacles"]
        if obstacles:
            c = obstacles[0]["circle"]["center"]
            return {"type": "careless", "target": list(c), "start": start, "stop": start + 5.0}
        return {"type": "careless", "start": start, "stop": start + 3.0}
    raise QPShareError(f"unknown user model '{user}'; choose one of {USERS}")


_FINE = 0.025
"""Cell size [m] at most of the grid on which solvability is decided."""


@lru_cache(maxsize=8)
def _fine_static(
    family: str, unknown_open: bool = True
) -> tuple[OccupancyGrid, NDArray[np.float64], NDArray[np.float64]]:
    # The true map refined to cells of at most _FINE (an occupied cell stays a solid square, now
    # made of k x k smaller ones), its exact distance to the squares, and its cell centres.
    grid = _grid(family)
    k = max(1, math.ceil(grid.resolution / _FINE - 1e-9))
    solid = grid.occupied if unknown_open else grid.blocked(True)
    occ = np.kron(solid, np.ones((k, k), dtype=bool))
    fine = OccupancyGrid(occ, resolution=grid.resolution / k, origin=grid.origin)
    distance = fine.distance_to_boxes(unknown_as_obstacle=False)
    rows, cols = occ.shape
    centres = fine.cell_to_world(np.indices((rows, cols)).transpose(1, 2, 0))
    return fine, distance, centres


def solvable(
    family: str,
    start: Sequence[float],
    goal: Sequence[float],
    circles: Sequence[tuple[float, float, float]],
    radius: float,
    unknown_open: bool = True,
) -> bool:
    """Whether the chair's disc can move from start to goal in the true world.

    The true world is the map's occupied cells as solid squares (unknown cells are open, as the
    simulated world has them) and the static circles.  The decision is made on the map refined to
    cells of at most 2.5 cm: a refined cell is free when the disc centred there clears every
    obstacle by half a refined cell, so the polyline through 4-connected free centres is a
    collision-free path for the disc (the distance is 1-Lipschitz).  It is a proof of
    solvability that can miss only a passage whose half-width exceeds the disc's radius by less
    than 2.5 cm (half a refined cell for the segments, half for where the centres fall).  No
    clearance margin is added: that margin is the planner's choice, not the task's.

    Args:
        family: Map family.
        start: Start of the disc's centre (x, y) [m].
        goal: Goal (x, y) [m].
        circles: Static circles (x, y, radius) [m].
        radius: Disc radius [m].
        unknown_open: Unknown cells are open, as in the simulated world; False counts them as
            walls, as the planner does (what the map knows rather than what is there).

    Returns:
        True when such a path exists.
    """
    ways = _free_fine(family, start, goal, circles, radius, unknown_open)
    if ways is None:
        return False
    _, free, (r0, c0), (r1, c1) = ways
    labels, _ = ndimage.label(free)
    return bool(labels[r0, c0] == labels[r1, c1])


def _free_fine(
    family: str,
    start: Sequence[float],
    goal: Sequence[float],
    circles: Sequence[tuple[float, float, float]],
    radius: float,
    unknown_open: bool,
) -> tuple[OccupancyGrid, NDArray[np.bool_], tuple[int, int], tuple[int, int]] | None:
    """The refined true map, where the disc is free on it, and the cells of start and goal.

    None when start or goal lies outside the map or where the disc does not fit.
    """
    fine, static, centres = _fine_static(family, unknown_open)
    distance = static
    for x, y, r in circles:
        distance = np.minimum(distance, np.hypot(centres[..., 0] - x, centres[..., 1] - y) - r)
    free = distance > radius + 0.5 * fine.resolution
    ends = fine.world_to_cell(np.array([start, goal], dtype=float))
    if not np.all(fine.contains(ends)):
        return None
    (r0, c0), (r1, c1) = ends
    if not (free[r0, c0] and free[r1, c1]):
        return None
    return fine, free, (int(r0), int(c0)), (int(r1), int(c1))


@lru_cache(maxsize=4096)
def episode_route_length(family: str, episode: int, base_seed: int = 0) -> float:
    """How far the chair's disc must go from start to goal in the episode's true world [m].

    The fast-marching distance through the free cells of :func:`solvable`'s refined map (static
    circles included, unknown cells open), read at the start: the shortest way's length to
    within the march's error (a few per cent on diagonals, upward) and the refinement's.  inf
    when the goal cannot be reached.

    Args:
        family: Map family.
        episode: Index.
        base_seed: Seed of the study.
    """
    if not episode_solvable(family, episode, base_seed):
        return math.inf
    plan = plan_episode(family, episode, base_seed)
    circles = _static_circles(plan.spec)
    start, goal = plan.path[0], plan.spec["goal"]
    ways = _free_fine(family, start, goal, circles, ChairParams().radius, True)
    assert ways is not None  # solvable: start and goal are free
    fine, free, _, (r1, c1) = ways
    grid = OccupancyGrid(~free, resolution=fine.resolution, origin=fine.origin)
    nav = NavigationFunction(grid, fine.cell_to_world(np.array([r1, c1])))
    phi, _ = nav.evaluate_point(float(start[0]), float(start[1]))
    return float(phi)


def _static_circles(spec: dict[str, Any]) -> list[tuple[float, float, float]]:
    out = []
    for o in spec["obstacles"]:
        c = o.get("circle")
        if c is not None and "waypoints" not in c and "velocity" not in c:
            out.append((float(c["center"][0]), float(c["center"][1]), float(c["radius"])))
    return out


@lru_cache(maxsize=4096)
def episode_solvable(
    family: str, episode: int, base_seed: int = 0, unknown_open: bool = True
) -> bool:
    """:func:`solvable` for one study episode, its static circles included (the walker is not).

    Args:
        family: Map family.
        episode: Index.
        base_seed: Seed of the study.
        unknown_open: As for :func:`solvable`.

    Returns:
        Whether the goal can be reached by the chair's disc in the episode's true world.
    """
    plan = plan_episode(family, episode, base_seed)
    radius = ChairParams().radius
    circles = _static_circles(plan.spec)
    return solvable(family, plan.path[0], plan.spec["goal"], circles, radius, unknown_open)
