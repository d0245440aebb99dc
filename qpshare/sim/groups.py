"""Built-in group scenarios: a chair following a walking companion, two chairs in formation.

Each builder returns a ready :class:`~qpshare.sim.fleet.Fleet`; ``fleet.run(seed)`` runs it.

* :func:`follow_companion` — a caregiver walks ahead to a spot beside the chair's goal, along
  their own path around the obstacles they see; the user drives the chair toward the goal (a little
  slower than the caregiver walks) and a :class:`~qpshare.control.behaviours.DistanceBand` keeps the
  chair between ``d_min`` and ``d_max`` of them.  On the built-in room (``paper_room``) an obstacle
  the map does not know stands on the chair's plan; on the real Willow Garage map (``willow``) a bin
  stands in the corridor and a person walks the other way.
* :func:`doorway_formation` — two chairs down the 1.8 m corridor of ``corridor_doorway``: the
  leader's user drives, the leader keeps to the middle of the corridor
  (:class:`~qpshare.control.behaviours.CorridorCentering`), the follower holds a diagonal slot
  behind it (:class:`~qpshare.control.behaviours.Formation`); at the 0.9 m doorway there is room for
  one chair at a time, and the formation gives way to the obstacle rows until both are through.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from qpshare.control.behaviours import BarrierBehaviour, CorridorCentering, DistanceBand, Formation
from qpshare.control.chair import ChairParams, ChairState
from qpshare.control.coordinators import QPCoordinator
from qpshare.planning.costmap import Costmap
from qpshare.planning.grid import OccupancyGrid
from qpshare.planning.navigation import DEFAULT_MARGIN, NavigationFunction
from qpshare.planning.replan import Replanner
from qpshare.sim.fleet import ChairSpec, Companion, Fleet, FleetEpisode
from qpshare.sim.scenarios import COORDINATORS, Scenario, load_scenario, make_coordinator
from qpshare.sim.scenarios.parts import uses_map
from qpshare.sim.users import Consistent, Noisy
from qpshare.sim.world import Circle, ConstantVelocity, Static, Waypoints, World

__all__ = [
    "COMPANION_MAPS",
    "GROUP_SCENARIOS",
    "CompanionSetting",
    "GroupScenario",
    "band_summary",
    "companion_distance",
    "doorway_formation",
    "follow_companion",
    "slot_error",
    "walking_path",
]


def _with_circles(grid: OccupancyGrid, circles: Sequence[Circle]) -> OccupancyGrid:
    """The grid with static circles burnt in as occupied cells."""
    occupied = grid.occupied.copy()
    rows, cols = np.indices(grid.shape)
    centres = grid.cell_to_world(np.stack([rows.ravel(), cols.ravel()], axis=1))
    for c in circles:
        inside = np.hypot(*(centres - np.asarray(c.center)).T) <= c.radius
        occupied |= inside.reshape(grid.shape)
    unknown = grid.unknown & ~occupied
    return OccupancyGrid(occupied, resolution=grid.resolution, origin=grid.origin, unknown=unknown)


def walking_path(
    grid: OccupancyGrid,
    start: tuple[float, float],
    goal: tuple[float, float],
    clearance: float = 0.4,
    spacing: float = 0.2,
) -> tuple[tuple[float, float], ...]:
    """A person's walk from start to goal, as :class:`~qpshare.sim.world.Waypoints` displacements.

    The walk follows the navigation function of the grid (cells closer than ``clearance`` to an
    obstacle are avoided), thinned to about one point per ``spacing``.

    Args:
        grid: What the person sees (the map with the obstacles they avoid burnt in).
        start: Start (x, y) [m].
        goal: Goal (x, y) [m].
        clearance: Distance kept from obstacles [m].
        spacing: Distance between waypoints [m].

    Returns:
        Displacements from start, ending at the goal.
    """
    nav = NavigationFunction(
        grid,
        goal,
        robot_radius=clearance,
        clearance_weight=2.0,
        clearance_distance=0.8,
        start=start,
    )
    path = nav.descend(start)
    keep = max(1, int(round(spacing / (0.5 * grid.resolution))))
    pts = np.vstack([path[keep::keep], np.asarray(goal, dtype=float)]) - np.asarray(start)
    return tuple((float(x), float(y)) for x, y in pts)


@dataclass(frozen=True)
class CompanionSetting:
    """Where a companion walks on a map.

    Attributes:
        scenario: Built-in scenario the chair's map, start and goal come from.
        start: The companion's start (x, y) [m].
        goal: Where the companion stops, beside the chair's goal [m].
        obstacles: Unmodelled obstacles (replacing the scenario's).
    """

    scenario: str
    start: tuple[float, float]
    goal: tuple[float, float]
    obstacles: tuple[Circle, ...]


COMPANION_MAPS: dict[str, CompanionSetting] = {
    "paper_room": CompanionSetting(
        "paper_room",
        (2.3, 4.6),
        (9.35, 2.9),
        (
            Circle((4.39, 5.21), 0.3),
            Circle((7.6, 7.2), 0.25, Waypoints(((0.0, -4.2),), 0.45, start_time=14.0)),
        ),
    ),
    "willow": CompanionSetting(
        "willow_corridor",
        (23.6, 21.2),
        (43.0, 21.0),
        (
            Circle((30.0, 20.4), 0.2),
            Circle((46.0, 20.35), 0.25, ConstantVelocity(-0.5, 0.0)),
        ),
    ),
}
"""Built-in settings of :func:`follow_companion`, by map name."""


def _qp(
    spec: str | dict[str, Any],
    behaviours: Sequence[BarrierBehaviour],
    chair: ChairParams,
    where: str,
) -> QPCoordinator:
    coordinator = make_coordinator(_spec(spec), chair, where)
    if not isinstance(coordinator, QPCoordinator):
        raise ValueError(
            f"{where}: behaviours need a QP coordinator, got {type(coordinator).__name__}"
        )
    return replace(coordinator, behaviours=tuple(behaviours))


def _spec(spec: str | dict[str, Any]) -> dict[str, Any]:
    if isinstance(spec, str):
        if spec not in COORDINATORS:
            raise ValueError(f"coordinator: expected one of {sorted(COORDINATORS)}, got {spec!r}")
        return dict(COORDINATORS[spec])
    return dict(spec)


def _planner(spec: str | dict[str, Any], nav: NavigationFunction, sc: Scenario) -> Replanner | None:
    # The mapping layer and replanning for a coordinator that asks for them, as a scenario has.
    if not uses_map(_spec(spec)):
        return None
    return Replanner(
        sc.grid,
        nav.goal,
        robot_radius=nav.robot_radius,
        margin=nav.margin,
        clearance_weight=sc.clearance_weight,
        clearance_distance=sc.clearance_distance,
        costmap=Costmap(sc.grid, noise_std=max(sc.laser.noise_std, sc.ir.noise_std)),
        nav=nav,
    )


def follow_companion(
    map_name: str = "paper_room",
    *,
    d_min: float = 0.9,
    d_max: float = 2.0,
    gain: float = 1.0,
    coordinator: str | dict[str, Any] = "qp",
    band: bool = True,
    walking_speed: float = 0.5,
    user_speed: float = 0.55,
    user_noise: float = 0.1,
    duration: float = 90.0,
    obstacles: Sequence[Circle] | None = None,
) -> Fleet:
    """A chair that follows a walking caregiver while its user drives (see the module).

    Args:
        map_name: A key of :data:`COMPANION_MAPS`.
        d_min: Nearest the chair's q may come to the caregiver's centre [m].
        d_max: Farthest it may fall behind [m].
        gain: Barrier gain of the band [1/s].
        coordinator: A preset of :data:`~qpshare.sim.scenarios.COORDINATORS` (a QP) or a spec;
            the default ``qp`` has the mapping layer and replanning, as the scenarios do.
        band: Whether the chair has the distance band at all (off: the same run without it).
        walking_speed: The caregiver's speed [m/s].
        user_speed: The user's stick deflection (times v_max for the speed asked).
        user_noise: Standard deviation of the noise on the stick.
        duration: Time limit [s].
        obstacles: Unmodelled obstacles instead of the map's built-in ones.

    Returns:
        The fleet (one chair named "chair", one companion named "carer").
    """
    if map_name not in COMPANION_MAPS:
        raise ValueError(f"map_name: expected one of {sorted(COMPANION_MAPS)}, got {map_name!r}")
    setting = COMPANION_MAPS[map_name]
    sc = load_scenario(setting.scenario)
    obstacles = setting.obstacles if obstacles is None else tuple(obstacles)
    seen = _with_circles(sc.grid, [c for c in obstacles if isinstance(c.motion, Static)])
    walk = walking_path(seen, setting.start, setting.goal)
    carer = Companion(
        "carer", Circle(setting.start, 0.25, Waypoints(walk, walking_speed, start_time=1.0))
    )
    behaviours = [DistanceBand("carer", d_min, d_max, gain)] if band else []
    user = Noisy(Consistent(angle=0.0, gain=user_speed), user_noise)
    nav = sc.navigation()
    if nav is None:
        raise ValueError(f"{setting.scenario}: the companion map's scenario needs a goal")
    chair = ChairSpec(
        "chair",
        sc.start,
        _qp(coordinator, behaviours, sc.chair, map_name),
        user,
        nav,
        sc.chair,
        planner=_planner(coordinator, nav, sc),
    )
    return Fleet(
        World(sc.grid, obstacles),
        [chair],
        [carer],
        dt=sc.tick,
        duration=duration,
        stall_time=15.0,
    )


def doorway_formation(
    *,
    offset: tuple[float, float] = (-1.1, -0.45),
    tolerance: float = 0.3,
    corridor_tolerance: float = 0.15,
    gain: float = 1.0,
    coordinator: str | dict[str, Any] = "qp-nomap",
    formation: bool = True,
    leader_speed: float = 0.6,
    duration: float = 60.0,
) -> Fleet:
    """Two chairs in formation down the corridor and through the doorway (see the module).

    Args:
        offset: The follower's slot in the leader's frame (forward, left) [m].
        tolerance: Radius of the slot [m].
        corridor_tolerance: How far the leader may stray from the corridor's middle [m].
        gain: Barrier gain of the behaviours [1/s].
        coordinator: A QP preset or spec, for both chairs.  The default stays ``qp-nomap``:
            with ``qp`` (barrier clearance 0.01 m on the map's exact squares) the follower,
            pulled toward its slot beside the doorway's jamb, deadlocks in front of the door
            in two of the seeds 0-2.
        formation: Whether the behaviours are on (off: the same run without them).
        leader_speed: The leader's user's stick deflection along the plan.
        duration: Time limit [s].

    Returns:
        The fleet (chairs "leader" and "follower").
    """
    sc = load_scenario("corridor_doorway")
    goal = (10.5, 3.0)
    leader_start = (2.2, 2.9, 0.0)
    follower_start = (leader_start[0] + offset[0] - sc.chair.d, 2.9 + offset[1], 0.0)
    follower_goal = (goal[0] + offset[0], goal[1] + offset[1])
    navs = []
    for start, g in ((leader_start, goal), (follower_start, follower_goal)):
        q0 = ChairState(*start).q(sc.chair.d)
        navs.append(
            NavigationFunction(
                sc.grid,
                g,
                robot_radius=sc.chair.radius,
                margin=DEFAULT_MARGIN if uses_map(_spec(coordinator)) else 0.0,
                clearance_weight=sc.clearance_weight,
                clearance_distance=sc.clearance_distance,
                start=q0,
            )
        )
    lead_b = [CorridorCentering(corridor_tolerance, gain=gain)] if formation else []
    follow_b = [Formation("leader", offset, tolerance, gain=gain)] if formation else []
    leader = ChairSpec(
        "leader",
        leader_start,
        _qp(coordinator, lead_b, sc.chair, "leader"),
        Consistent(angle=0.0, gain=leader_speed),
        navs[0],
        sc.chair,
        planner=_planner(coordinator, navs[0], sc),
    )
    follower = ChairSpec(
        "follower",
        follower_start,
        _qp(coordinator, follow_b, sc.chair, "follower"),
        nav=navs[1],
        chair=sc.chair,
        planner=_planner(coordinator, navs[1], sc),
    )
    return Fleet(World(sc.grid), [leader, follower], dt=sc.tick, duration=duration, stall_time=15.0)


def companion_distance(
    run: FleetEpisode, chair: str = "chair", companion: str = "carer"
) -> NDArray[np.float64]:
    """Distance from a chair's q to a companion's centre at every tick time [m]."""
    out: NDArray[np.float64] = np.hypot(*(run.q(chair) - run.companions[companion]).T)
    return out


def slot_error(
    run: FleetEpisode, formation: Formation, follower: str = "follower"
) -> NDArray[np.float64]:
    """Distance from the follower's q to its slot behind the leader at every tick time [m]."""
    leader = np.column_stack([run.q(formation.leader), run.column(formation.leader, "theta")])
    out: NDArray[np.float64] = np.hypot(*(run.q(follower) - formation.target(leader)).T)
    return out


def band_summary(
    values: NDArray[np.float64], lo: float, hi: float, tolerance: float = 0.05
) -> dict[str, float]:
    """How well a band ``[lo, hi]`` held over a run, counted from when it was first reached.

    Args:
        values: The banded quantity at every tick [m].
        lo: Lower bound [m].
        hi: Upper bound [m].
        tolerance: Slack allowed on either side [m].

    Returns:
        ``reached_at`` (tick index, NaN if never), ``inside`` (fraction of ticks within the
        band ± tolerance after that), ``min`` and ``max`` after that [m].
    """
    inside = np.flatnonzero((values >= lo) & (values <= hi))
    if not len(inside):
        return {"reached_at": math.nan, "inside": math.nan, "min": math.nan, "max": math.nan}
    after = values[inside[0] :]
    ok = (after >= lo - tolerance) & (after <= hi + tolerance)
    return {
        "reached_at": float(inside[0]),
        "inside": float(ok.mean()),
        "min": float(after.min()),
        "max": float(after.max()),
    }


@dataclass(frozen=True)
class GroupScenario:
    """A built-in group scenario and the banded quantity it is judged by.

    Attributes:
        build: Makes the fleet, with its behaviours on (True) or off (False).
        measure: The banded quantity of a run at every tick time.
        chair: The chair whose behaviour the band belongs to (its slack marks the figures).
        band: (lo, hi) of the band [m].
        quantity: What the banded quantity is.
    """

    build: Callable[[bool], Fleet]
    measure: Callable[[FleetEpisode], NDArray[np.float64]]
    chair: str
    band: tuple[float, float]
    quantity: str

    @property
    def label(self) -> str:
        """The quantity with its unit, for an axis."""
        return f"{self.quantity} [m]"


_SLOT = Formation("leader", (-1.1, -0.45), 0.3)

GROUP_SCENARIOS: dict[str, GroupScenario] = {
    "follow_paper_room": GroupScenario(
        lambda on: follow_companion("paper_room", band=on),
        companion_distance,
        "chair",
        (0.9, 2.0),
        "distance to the caregiver",
    ),
    "follow_willow": GroupScenario(
        lambda on: follow_companion("willow", band=on),
        companion_distance,
        "chair",
        (0.9, 2.0),
        "distance to the caregiver",
    ),
    "doorway_formation": GroupScenario(
        lambda on: doorway_formation(formation=on),
        lambda run: slot_error(run, _SLOT),
        "follower",
        (0.0, _SLOT.tolerance),
        "follower's distance to its slot",
    ),
}
"""The group scenarios of ``qpshare group`` and ``experiments/formation.py``, by name."""
