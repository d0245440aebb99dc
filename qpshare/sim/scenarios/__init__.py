"""Scenario files: YAML descriptions of an episode, validated field by field.

A scenario names the map (a built-in name, a ROS map YAML path relative to the scenario file, or
``shared:FOLDER/FILE.yaml`` for the shared real maps), the start pose, the goal, the unmodelled
obstacles, the user model, the coordinator and its parameters, the tick, the duration and the
seed.  :func:`load_scenario` turns it into a :class:`Scenario`; every problem raises
:class:`~qpshare.errors.ScenarioError` naming the file and the field.  The built-in scenarios
live beside this module (:data:`BUILTIN_SCENARIOS`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from qpshare.control.chair import ChairParams, ChairState
from qpshare.control.tracking import MotionTracker
from qpshare.errors import GoalError, MapError, QPShareError, ScenarioError, one_line
from qpshare.planning.builtin_maps import BUILTIN_MAPS, builtin_map
from qpshare.planning.costmap import Costmap
from qpshare.planning.grid import OccupancyGrid
from qpshare.planning.mapfile import load_map
from qpshare.planning.navigation import DEFAULT_MARGIN, NavigationFunction
from qpshare.planning.replan import Replanner
from qpshare.sim.people import Crowd, Person
from qpshare.sim.scenarios.fields import Fields, yaml_problem
from qpshare.sim.scenarios.parts import (
    COORDINATORS,
    check_clear,
    make_coordinator,
    make_obstacle,
    make_people,
    make_user,
    resolve_shared_map,
    social_walkers,
    uses_map,
)
from qpshare.sim.sensors import IRSensors, Laser
from qpshare.sim.simulator import DEFAULT_STALL_TIME, Simulator
from qpshare.sim.world import Circle, Polygon, World

__all__ = [
    "BUILTIN_SCENARIOS",
    "COORDINATORS",
    "Scenario",
    "load_scenario",
    "make_coordinator",
    "resolve_shared_map",
]

HERE = Path(__file__).resolve().parent
BUILTIN_SCENARIOS = tuple(sorted(p.stem for p in HERE.glob("*.yaml")))

_TOP = {
    "name",
    "description",
    "map",
    "start",
    "goal",
    "robot",
    "navigation",
    "obstacles",
    "user",
    "coordinator",
    "sensors",
    "tick",
    "duration",
    "seed",
    "goal_tolerance",
    "goal_speed",
    "stall_time",
    "people",
}


@dataclass
class Scenario:
    """A validated scenario, ready to build simulators from.

    Attributes:
        name: Scenario name.
        description: What it shows.
        grid: The nominal (and true static) map.
        start: Axle start pose (x, y, θ).
        goal: Goal (x, y), or None.
        chair: The chair.
        obstacles: Unmodelled obstacles.
        user_spec: The user mapping (a user is built fresh for every simulator).
        coordinator_spec: The coordinator mapping.
        laser: Front laser.
        ir: Rear IR sensors.
        tick: Tick [s].
        duration: Time limit [s].
        seed: Default seed.
        goal_tolerance: Arrival distance [m].
        goal_speed: Planner speed [m/s], or None for the chair's v_max.
        clearance_weight: Clearance cost of the navigation function.
        clearance_distance: Reach of the clearance cost [m].
        stall_time: End a run as "stalled" when q has moved less than 5 cm in this long [s]
            (the comparison study's rule); None lets a deadlock run to the time limit.
        source: File it came from.
        people: Simulated people who walk by the social force (:mod:`qpshare.sim.people`).
        inattentive: Share of them (those without ``attentive``) who avoid nothing.
    """

    name: str
    description: str
    grid: OccupancyGrid
    start: tuple[float, float, float]
    goal: tuple[float, float] | None
    chair: ChairParams
    obstacles: list[Circle | Polygon]
    user_spec: dict[str, Any]
    coordinator_spec: dict[str, Any]
    laser: Laser
    ir: IRSensors
    tick: float = 0.05
    duration: float = 60.0
    seed: int = 0
    goal_tolerance: float = 0.25
    goal_speed: float | None = None
    clearance_weight: float = 0.0
    clearance_distance: float = 1.0
    stall_time: float | None = DEFAULT_STALL_TIME
    source: str = ""
    people: tuple[Person, ...] = ()
    inattentive: float = 0.0
    _nav: NavigationFunction | None = field(default=None, init=False, repr=False)

    @classmethod
    def autonomous(
        cls,
        grid: OccupancyGrid,
        start: tuple[float, float, float],
        goal: tuple[float, float],
        coordinator: str,
        *,
        obstacles: Sequence[Circle | Polygon] = (),
        noise: float = 0.0,
        duration: float = 60.0,
    ) -> Scenario:
        """A scenario made in code: the autonomous user on a grid, a named coordinator.

        Args:
            grid: The map (nominal and true static).
            start: Axle start pose (x [m], y [m], θ [rad]).
            goal: Goal (x, y) [m].
            coordinator: A name of :data:`COORDINATORS`.
            obstacles: Unmodelled obstacles.
            noise: Range noise of the laser and the IR sensors [m].
            duration: Time limit [s].

        Returns:
            The scenario (its ``simulator()`` wires the mapping layer and the tracker of
            moving returns for the map variants).
        """
        return cls(
            name=coordinator,
            description="",
            grid=grid,
            start=start,
            goal=goal,
            chair=ChairParams(),
            obstacles=list(obstacles),
            user_spec={"type": "autonomous"},
            coordinator_spec=dict(COORDINATORS[coordinator]),
            laser=Laser(noise_std=noise),
            ir=IRSensors(noise_std=noise),
            duration=duration,
        )

    def navigation(self) -> NavigationFunction | None:
        """The navigation function to the goal (built once), or None without a goal."""
        if self.goal is None:
            return None
        if self._nav is None:
            q0 = ChairState(*self.start).q(self.chair.d)
            self._nav = NavigationFunction(
                self.grid,
                self.goal,
                robot_radius=self.chair.radius,
                margin=DEFAULT_MARGIN,
                start=q0,
                clearance_weight=self.clearance_weight,
                clearance_distance=self.clearance_distance,
            )
        return self._nav

    def with_coordinator(self, spec: dict[str, Any]) -> Scenario:
        """The same scenario with another coordinator."""
        out = replace(self, coordinator_spec=dict(spec))
        out._nav = self._nav
        return out

    def planned_path(self) -> NDArray[np.float64] | None:
        """The plan: the descent of −∇φ from the start's control point (k, 2) [m], or None."""
        nav = self.navigation()
        if nav is None:
            return None
        return nav.descend(ChairState(*self.start).q(self.chair.d))

    def simulator(self) -> Simulator:
        """A fresh simulator of the scenario (call ``run(seed)`` on it).

        A coordinator on the mapping layer (``map: true``) gets the replanner and the tracker
        of moving returns (:class:`~qpshare.control.tracking.MotionTracker`): the layer takes
        out the returns the static map explains, so what the tracker follows is what is not on
        the map.
        """
        where = self.source or self.name
        crowd = Crowd(self.people, self.grid, inattentive=self.inattentive) if self.people else None
        world = World(self.grid, [*self.obstacles, *(crowd.obstacles if crowd else ())])
        user = make_user(Fields(self.user_spec, where, "user"))
        coordinator = make_coordinator(self.coordinator_spec, self.chair, where)
        nav = self.navigation()
        planner = None
        if nav is not None and uses_map(self.coordinator_spec):
            costmap = Costmap(self.grid, noise_std=max(self.laser.noise_std, self.ir.noise_std))
            planner = Replanner(
                self.grid,
                nav.goal,
                robot_radius=nav.robot_radius,
                margin=nav.margin,
                clearance_weight=self.clearance_weight,
                clearance_distance=self.clearance_distance,
                costmap=costmap,
                nav=nav,
            )
        return Simulator(
            world,
            coordinator,
            self.start,
            nav,
            user,
            self.chair,
            self.laser,
            self.ir,
            self.tick,
            self.duration,
            self.goal_tolerance,
            self.goal_speed,
            stall_time=self.stall_time,
            people=crowd,
            planner=planner,
            tracker=None if planner is None else MotionTracker(decel=self.chair.a_max),
        )


def _load_grid(f: Fields, base: Path) -> OccupancyGrid:
    value = f.data.get("map")
    if not isinstance(value, str) or not value:
        raise f.fail(
            "map", f"expected a built-in map name {sorted(BUILTIN_MAPS)} or a map YAML path"
        )
    try:
        if value in BUILTIN_MAPS:
            return builtin_map(value)
        if value.startswith("shared:"):
            return load_map(resolve_shared_map(value.removeprefix("shared:")))
        path = Path(value)
        return load_map(path if path.is_absolute() else base / path)
    except MapError as exc:
        raise f.fail("map", str(exc)) from exc


def load_scenario(source: str | Path | dict[str, Any]) -> Scenario:
    """Load and validate a scenario.

    Args:
        source: A built-in scenario name, a YAML file, or an already parsed mapping.

    Returns:
        The scenario (the navigation function is built lazily, on first use).

    Raises:
        ScenarioError: The file is missing or not YAML, or a field is missing or invalid; the
            message names the file and the field.
    """
    if isinstance(source, dict):
        data, where, base = source, "<scenario>", Path.cwd()
    else:
        path = HERE / f"{source}.yaml" if str(source) in BUILTIN_SCENARIOS else Path(source)
        where, base = str(path), path.parent
        if not path.is_file():
            raise ScenarioError(
                f"{path}: scenario not found (built-in: {', '.join(BUILTIN_SCENARIOS)})"
            )
        try:
            data = yaml.safe_load(path.read_bytes().decode("utf-8"))
        except UnicodeDecodeError as exc:
            raise ScenarioError(f"{path}: not UTF-8 text (a binary file?): {exc.reason}") from exc
        except yaml.YAMLError as exc:
            raise ScenarioError(f"{path}: not valid YAML: {yaml_problem(exc)}") from exc
        except (OSError, RecursionError) as exc:
            raise ScenarioError(f"{path}: cannot read: {one_line(exc)}") from exc
    f = Fields(data, where, "")
    f.known(_TOP)
    grid = _load_grid(f, base)
    x, y, th = f.vector("start", 3)
    goal: tuple[float, float] | None = None
    if f.data.get("goal") is not None:
        gx, gy = f.vector("goal", 2)
        goal = (gx, gy)
    r = f.sub("robot")
    r.known({"radius", "d", "v_max", "omega_max", "a_max", "alpha_max", "laser_offset"})
    defaults = ChairParams()
    try:
        chair = ChairParams(**{k: r.number(k, getattr(defaults, k)) for k in r.data})
    except ValueError as exc:
        raise r.fail(next(iter(r.data)), str(exc)) from exc
    nav = f.sub("navigation")
    nav.known({"clearance_weight", "clearance_distance"})
    obstacles_raw = f.data.get("obstacles", []) or []
    if not isinstance(obstacles_raw, list):
        raise f.fail("obstacles", "expected a list")
    obstacles = []
    for i, item in enumerate(obstacles_raw):
        try:
            obstacles.append(make_obstacle(item, where, f"obstacles[{i}]"))
        except ValueError as exc:
            if isinstance(exc, QPShareError):
                raise
            raise ScenarioError(f"{where}: field 'obstacles[{i}]': {exc}") from exc
    user_spec = f.data.get("user", {}) or {}
    make_user(Fields(user_spec, where, "user"))
    coord_spec = f.data.get("coordinator", {"type": "qp"}) or {"type": "qp"}
    Fields(coord_spec, where, "coordinator")  # a mapping, or a ScenarioError naming it
    laser_f = f.sub("sensors").sub("laser")
    ir_f = f.sub("sensors").sub("ir")
    f.sub("sensors").known({"laser", "ir"})
    laser_keys = {"range_max", "noise_std", "dropout", "range_min"}
    laser_f.known(laser_keys)
    ir_f.known(laser_keys)
    try:
        laser_kw: dict[str, Any] = {k: laser_f.number(k) for k in laser_f.data}
        ir_kw: dict[str, Any] = {k: ir_f.number(k) for k in ir_f.data}
        laser = Laser(**laser_kw, offset=chair.laser_offset)
        ir = IRSensors(**ir_kw)
    except ValueError as exc:
        if isinstance(exc, QPShareError):
            raise
        raise f.fail("sensors", str(exc)) from exc
    goal_speed = f.number("goal_speed", positive=True) if "goal_speed" in f.data else None
    stall_time: float | None = DEFAULT_STALL_TIME
    if "stall_time" in f.data:
        stall_time = None if f.data["stall_time"] is None else f.number("stall_time", positive=True)
    people, inattentive = make_people(f.sub("people"))
    if f.sub("people").boolean("social_waypoints", False):
        obstacles, walkers = social_walkers(obstacles)
        people = (*people, *walkers)
    seed = f.data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise f.fail("seed", f"expected a non-negative integer, got {seed!r}")
    scenario = Scenario(
        name=f.string("name", Path(where).stem),
        description=f.string("description", ""),
        grid=grid,
        start=(x, y, th),
        goal=goal,
        chair=chair,
        obstacles=obstacles,
        user_spec=dict(user_spec),
        coordinator_spec=dict(coord_spec),
        laser=laser,
        ir=ir,
        tick=f.number("tick", 0.05, positive=True),
        duration=f.number("duration", 60.0, positive=True),
        seed=seed,
        goal_tolerance=f.number("goal_tolerance", 0.25, positive=True),
        goal_speed=goal_speed,
        clearance_weight=nav.number("clearance_weight", 0.0, minimum=0.0),
        clearance_distance=nav.number("clearance_distance", 1.0, positive=True),
        stall_time=stall_time,
        source=where,
        people=people,
        inattentive=inattentive,
    )
    make_coordinator(scenario.coordinator_spec, chair, where)
    check_clear(f, grid, chair, (x, y, th), goal, obstacles)
    try:
        scenario.navigation()
    except GoalError as exc:
        raise f.fail("start" if str(exc).startswith("start") else "goal", str(exc)) from exc
    return scenario
