"""Scenario files: YAML descriptions of an episode, validated field by field.

A scenario names the map (a built-in name, a ROS map YAML path relative to the scenario file, or
``shared:FOLDER/FILE.yaml`` for the shared real maps), the start pose, the goal, the unmodelled
obstacles, the user model, the coordinator and its parameters, the tick, the duration and the
seed.  :func:`load_scenario` turns it into a :class:`Scenario`; every problem raises
:class:`~qpshare.errors.ScenarioError` naming the file and the field.  The built-in scenarios
live beside this module (:data:`BUILTIN_SCENARIOS`).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import yaml

from qpshare.control.chair import ChairParams, ChairState
from qpshare.control.constraints import DEFAULT_C_MIN
from qpshare.control.coordinators import Coordinator, PaperCoordinator, QPCoordinator
from qpshare.errors import GoalError, MapError, QPShareError, ScenarioError, SolverError
from qpshare.planning.builtin_maps import BUILTIN_MAPS, builtin_map
from qpshare.planning.grid import OccupancyGrid, load_map
from qpshare.planning.navigation import NavigationFunction
from qpshare.sim.sensors import IRSensors, Laser
from qpshare.sim.simulator import Simulator
from qpshare.sim.users import (
    Autonomous,
    Careless,
    Consistent,
    GoalDirected,
    Noisy,
    Scripted,
    Tremor,
    User,
)
from qpshare.sim.world import Circle, ConstantVelocity, Motion, Polygon, Static, Waypoints, World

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

COORDINATORS: dict[str, dict[str, Any]] = {
    "paper": {"type": "paper"},
    "qp-paper": {"type": "qp", "stop_rule": "paper"},
    "qp-limits": {"type": "qp", "stop_rule": "paper", "speed_limits": True},
    "qp-barrier": {"type": "qp", "stop_rule": "none", "barrier_gain": 1.5},
    "qp": {"type": "qp", "stop_rule": "none", "barrier_gain": 1.5, "speed_limits": True},
}
"""Named coordinator settings: the paper's heuristic; the QP with the paper's rows (its special
case); the same with the chair's speed and acceleration limits as rows; the QP with barrier rows;
and the default ``qp``, barrier rows and the chair's limits together."""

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
}


class _Fields:
    """Reads fields of one mapping, naming them in errors."""

    def __init__(self, data: Any, where: str, path: str) -> None:
        if not isinstance(data, dict):
            raise ScenarioError(f"{where}: field '{path}' must be a mapping, got {data!r}")
        self.data = data
        self.where = where
        self.path = path

    def name(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def fail(self, key: str, what: str) -> ScenarioError:
        return ScenarioError(f"{self.where}: field '{self.name(key)}': {what}")

    def known(self, allowed: set[str]) -> None:
        for key in self.data:
            if key not in allowed:
                raise self.fail(str(key), f"unknown field (expected one of {sorted(allowed)})")

    def number(
        self,
        key: str,
        default: float | None = None,
        *,
        positive: bool = False,
        minimum: float | None = None,
    ) -> float:
        if key not in self.data:
            if default is None:
                raise self.fail(key, "missing")
            return default
        v = self.data[key]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(float(v)):
            raise self.fail(key, f"expected a finite number, got {v!r}")
        if positive and v <= 0:
            raise self.fail(key, f"expected a positive number, got {v!r}")
        if minimum is not None and v < minimum:
            raise self.fail(key, f"expected a number >= {minimum}, got {v!r}")
        return float(v)

    def vector(
        self, key: str, n: int, default: tuple[float, ...] | None = None
    ) -> tuple[float, ...]:
        if key not in self.data:
            if default is None:
                raise self.fail(key, "missing")
            return default
        v = self.data[key]
        ok = isinstance(v, list | tuple) and len(v) == n
        ok = ok and all(not isinstance(x, bool) and isinstance(x, int | float) for x in v)
        if not ok or not all(math.isfinite(float(x)) for x in v):
            raise self.fail(key, f"expected a list of {n} finite numbers, got {v!r}")
        return tuple(float(x) for x in v)

    def boolean(self, key: str, default: bool) -> bool:
        v = self.data.get(key, default)
        if not isinstance(v, bool):
            raise self.fail(key, f"expected true or false, got {v!r}")
        return v

    def string(self, key: str, default: str | None = None, choices: tuple[str, ...] = ()) -> str:
        if key not in self.data:
            if default is None:
                raise self.fail(key, "missing")
            return default
        v = self.data[key]
        if not isinstance(v, str) or (choices and v not in choices):
            raise self.fail(
                key,
                f"expected one of {list(choices)}, got {v!r}"
                if choices
                else f"expected a string, got {v!r}",
            )
        return v

    def sub(self, key: str) -> _Fields:
        return _Fields(self.data.get(key, {}), self.where, self.name(key))


def resolve_shared_map(rel: str) -> Path:
    """Find ``FOLDER/FILE.yaml`` among the shared real maps.

    Looks in ``$QPSHARE_MAPS``, then ``../shared/maps`` and ``shared/maps`` from the current
    folder, then ``../shared/maps`` beside a source checkout of qpshare.

    Args:
        rel: Path inside the shared maps folder.

    Returns:
        The path of the file.

    Raises:
        MapError: It is in none of those places.
    """
    roots = []
    if os.environ.get("QPSHARE_MAPS"):
        roots.append(Path(os.environ["QPSHARE_MAPS"]))
    cwd = Path.cwd()
    roots += [
        cwd.parent / "shared" / "maps",
        cwd / "shared" / "maps",
        HERE.parents[2] / "shared" / "maps",
    ]
    for root in roots:
        if (root / rel).is_file():
            return root / rel
    raise MapError(f"shared map '{rel}' not found in {[str(r) for r in roots]} (set QPSHARE_MAPS)")


def _motion(f: _Fields) -> Motion:
    if "velocity" in f.data and "waypoints" in f.data:
        raise f.fail("velocity", "give either velocity or waypoints, not both")
    if "velocity" in f.data:
        vx, vy = f.vector("velocity", 2)
        return ConstantVelocity(vx, vy)
    if "waypoints" in f.data:
        pts = f.data["waypoints"]
        if not isinstance(pts, list) or not pts:
            raise f.fail("waypoints", "expected a list of [dx, dy] displacements")
        sub = _Fields({f"{i}": p for i, p in enumerate(pts)}, f.where, f.name("waypoints"))
        points = tuple((v[0], v[1]) for v in (sub.vector(f"{i}", 2) for i in range(len(pts))))
        return Waypoints(
            points,
            f.number("speed", positive=True),
            f.number("start_time", 0.0),
            f.boolean("loop", False),
        )
    return Static()


def _obstacle(item: Any, where: str, path: str) -> Circle | Polygon:
    if (
        not isinstance(item, dict)
        or len(item) != 1
        or next(iter(item)) not in ("circle", "polygon")
    ):
        raise ScenarioError(
            f"{where}: field '{path}': expected {{circle: ...}} or {{polygon: ...}}"
        )
    kind = next(iter(item))
    f = _Fields(item[kind], where, f"{path}.{kind}")
    motion_keys = {"velocity", "waypoints", "speed", "start_time", "loop"}
    if kind == "circle":
        f.known({"center", "radius"} | motion_keys)
        cx, cy = f.vector("center", 2)
        return Circle((cx, cy), f.number("radius", positive=True), _motion(f))
    f.known({"vertices"} | motion_keys)
    verts = f.data.get("vertices")
    if not isinstance(verts, list) or len(verts) < 3:
        raise f.fail("vertices", "expected a list of at least 3 [x, y] corners")
    sub = _Fields({f"{i}": v for i, v in enumerate(verts)}, where, f.name("vertices"))
    corners = tuple(tuple(sub.vector(f"{i}", 2)) for i in range(len(verts)))
    return Polygon(corners, _motion(f))  # type: ignore[arg-type]


def _user(f: _Fields) -> User:
    kinds = ("autonomous", "scripted", "goal_directed", "consistent", "careless")
    kind = f.string("type", "autonomous", kinds)
    common = {"type", "noise", "tremor", "start", "stop"}
    user: User
    if kind == "autonomous":
        f.known({"type", "noise", "tremor"})
        user = Autonomous()
    elif kind == "scripted":
        f.known({"type", "noise", "tremor", "timeline"})
        tl = f.data.get("timeline")
        if not isinstance(tl, list) or not tl:
            raise f.fail("timeline", "expected a list of [t_start, t_end, forward, left]")
        sub = _Fields({f"{i}": e for i, e in enumerate(tl)}, f.where, f.name("timeline"))
        entries = [sub.vector(f"{i}", 4) for i in range(len(tl))]
        user = Scripted([(a, b, c, d) for a, b, c, d in entries])
    elif kind == "goal_directed":
        f.known(common | {"target", "let_go_radius", "gain"})
        tx, ty = f.vector("target", 2)
        user = GoalDirected(
            (tx, ty),
            f.number("start", 0.0),
            f.number("stop", math.inf),
            f.number("let_go_radius", 0.4, positive=True),
            f.number("gain", 1.0),
        )
    elif kind == "consistent":
        f.known(common | {"angle", "gain"})
        user = Consistent(
            f.number("start", 0.0),
            f.number("stop", math.inf),
            math.radians(f.number("angle", 25.0)),
            f.number("gain", 0.8),
        )
    else:
        f.known(common | {"target"})
        target = tuple(f.vector("target", 2)) if "target" in f.data else None
        user = Careless(target, f.number("start", 0.0), f.number("stop", math.inf))  # type: ignore[arg-type]
    if "noise" in f.data:
        user = Noisy(user, f.number("noise", minimum=0.0))
    if "tremor" in f.data:
        t = f.sub("tremor")
        t.known({"amplitude", "frequency"})
        user = Tremor(
            user, t.number("amplitude", 0.3, minimum=0.0), t.number("frequency", 5.0, positive=True)
        )
    return user


def make_coordinator(
    spec: dict[str, Any], chair: ChairParams, where: str = "coordinator"
) -> Coordinator:
    """A coordinator from a mapping such as ``{type: qp, delta: 0.5, backend: exact}``.

    Args:
        spec: ``type`` ("paper" or "qp") and the coordinator's keyword arguments; the limits are
            in degrees (``phi_limit_deg``, ``gamma_limit_deg``).
        chair: The chair.
        where: File name for error messages.

    Returns:
        The coordinator.

    Raises:
        ScenarioError: A field is unknown or invalid, or the backend cannot be made.
    """
    f = _Fields(spec, where, "coordinator")
    kind = f.string("type", "qp", ("paper", "qp"))
    paper_keys = {"type", "delta", "phi_limit_deg", "gamma_limit_deg"}
    qp_keys = paper_keys | {"stop_rule", "speed_limits", "barrier_gain", "c_min", "backend"}
    f.known(paper_keys if kind == "paper" else qp_keys)
    kw: dict[str, Any] = {"delta": f.number("delta", 0.5, positive=True), "chair": chair}
    if "phi_limit_deg" in f.data:
        kw["phi_limit"] = math.radians(f.number("phi_limit_deg", positive=True))
    if "gamma_limit_deg" in f.data:
        kw["gamma_limit"] = math.radians(f.number("gamma_limit_deg", positive=True))
    if kind == "paper":
        return PaperCoordinator(**kw)
    kw["stop_rule"] = f.string("stop_rule", "paper", ("paper", "none"))
    kw["speed_limits"] = f.boolean("speed_limits", False)
    kw["barrier_gain"] = f.number("barrier_gain", 0.0, minimum=0.0)
    kw["c_min"] = f.number("c_min", DEFAULT_C_MIN, minimum=0.0)
    kw["backend"] = f.string("backend", "exact")
    try:
        return QPCoordinator(**kw)
    except SolverError as exc:
        raise f.fail("backend", str(exc)) from exc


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
        source: File it came from.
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
    source: str = ""
    _nav: NavigationFunction | None = field(default=None, init=False, repr=False)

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

    def simulator(self, *, plan_only: bool = False) -> Simulator:
        """A fresh simulator of the scenario.

        Args:
            plan_only: No unmodelled obstacle and no user: the path the plan alone takes.

        Returns:
            The simulator (call ``run(seed)`` on it).
        """
        where = self.source or self.name
        world = World(self.grid, [] if plan_only else self.obstacles)
        user = Autonomous() if plan_only else _user(_Fields(self.user_spec, where, "user"))
        coordinator = make_coordinator(self.coordinator_spec, self.chair, where)
        return Simulator(
            world,
            coordinator,
            self.start,
            self.navigation(),
            user,
            self.chair,
            self.laser,
            self.ir,
            self.tick,
            self.duration,
            self.goal_tolerance,
            self.goal_speed,
        )


def _load_grid(f: _Fields, base: Path) -> OccupancyGrid:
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
            data = yaml.safe_load(path.read_text())
        except yaml.YAMLError as exc:
            raise ScenarioError(f"{path}: not valid YAML: {exc}") from exc
    f = _Fields(data, where, "")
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
            obstacles.append(_obstacle(item, where, f"obstacles[{i}]"))
        except ValueError as exc:
            if isinstance(exc, QPShareError):
                raise
            raise ScenarioError(f"{where}: field 'obstacles[{i}]': {exc}") from exc
    user_spec = f.data.get("user", {}) or {}
    _user(_Fields(user_spec, where, "user"))
    coord_spec = f.data.get("coordinator", {"type": "qp"}) or {"type": "qp"}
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
        source=where,
    )
    make_coordinator(scenario.coordinator_spec, chair, where)
    try:
        scenario.navigation()
    except GoalError as exc:
        raise f.fail("goal", str(exc)) from exc
    return scenario
