"""The parts of a scenario: coordinators by name, user models, unmodelled obstacles, shared maps."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from qpshare.control.chair import ChairParams, ChairState
from qpshare.control.constraints import DEFAULT_C_MIN
from qpshare.control.coordinators import Coordinator, PaperCoordinator, QPCoordinator
from qpshare.errors import MapError, ScenarioError, SolverError
from qpshare.planning.grid import OccupancyGrid
from qpshare.planning.navigation import DEFAULT_MARGIN
from qpshare.sim.contact import nearest_wall_point
from qpshare.sim.people import Person
from qpshare.sim.scenarios.fields import Fields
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
from qpshare.sim.world import (
    Circle,
    ConstantVelocity,
    Motion,
    Polygon,
    Static,
    Waypoints,
    obstacle_distance,
)

__all__ = [
    "COORDINATORS",
    "check_clear",
    "make_coordinator",
    "make_obstacle",
    "make_people",
    "make_user",
    "resolve_shared_map",
    "social_walkers",
    "uses_map",
]

_CHECKOUT = Path(__file__).resolve().parents[3]

COORDINATORS: dict[str, dict[str, Any]] = {
    "paper": {"type": "paper"},
    "qp-paper": {"type": "qp", "stop_rule": "paper"},
    "qp-limits": {"type": "qp", "stop_rule": "paper", "speed_limits": True},
    "qp-barrier": {"type": "qp", "stop_rule": "none", "barrier_gain": 1.5},
    "qp-nomap": {"type": "qp", "stop_rule": "none", "barrier_gain": 1.5, "speed_limits": True},
    "paper+map": {"type": "paper", "map": True},
    "qp+map": {
        "type": "qp",
        "stop_rule": "none",
        "barrier_gain": 1.5,
        "speed_limits": True,
        "c_min": DEFAULT_MARGIN / 2.0,
        "map": True,
    },
}
"""Named coordinator settings: the paper's heuristic; the QP with the paper's rows (its special
case); the same with the chair's speed and acceleration limits as rows; the QP with barrier rows;
``qp-nomap``, barrier rows and the chair's limits together; and ``paper+map`` and ``qp+map``, the
paper's heuristic and ``qp-nomap`` on the mapping layer with replanning
(:class:`~qpshare.planning.replan.Replanner`).  ``qp+map`` keeps half the plan's margin as its
barrier clearance ``c_min`` (0.01 m): with the default 0.05 m a 0.8 m door, 0.05 m a side for the
0.7 m chair, is approached only asymptotically and never passed, and a ``c_min`` equal to the
margin does the same wherever the plan runs at exactly the margin; the layer keeps range noise out
of the rows near known walls, which is what the larger ``c_min`` guarded against.  The default
``qp`` is ``qp+map``."""
COORDINATORS["qp"] = dict(COORDINATORS["qp+map"])


def uses_map(spec: dict[str, Any]) -> bool:
    """Whether a coordinator mapping asks for the mapping layer and replanning (``map: true``)."""
    return bool(spec.get("map", False))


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
        _CHECKOUT.parent / "shared" / "maps",
    ]
    for root in roots:
        if (root / rel).is_file():
            return root / rel
    raise MapError(f"shared map '{rel}' not found in {[str(r) for r in roots]} (set QPSHARE_MAPS)")


def _motion(f: Fields) -> Motion:
    if "velocity" in f.data and "waypoints" in f.data:
        raise f.fail("velocity", "give either velocity or waypoints, not both")
    if "velocity" in f.data:
        vx, vy = f.vector("velocity", 2)
        return ConstantVelocity(vx, vy)
    if "waypoints" in f.data:
        pts = f.data["waypoints"]
        if not isinstance(pts, list) or not pts:
            raise f.fail("waypoints", "expected a list of [dx, dy] displacements")
        sub = Fields({f"{i}": p for i, p in enumerate(pts)}, f.where, f.name("waypoints"))
        points = tuple((v[0], v[1]) for v in (sub.vector(f"{i}", 2) for i in range(len(pts))))
        return Waypoints(
            points,
            f.number("speed", positive=True),
            f.number("start_time", 0.0),
            f.boolean("loop", False),
        )
    return Static()


def make_obstacle(item: Any, where: str, path: str) -> Circle | Polygon:
    """An unmodelled obstacle from ``{circle: {...}}`` or ``{polygon: {...}}``, moving or not."""
    if (
        not isinstance(item, dict)
        or len(item) != 1
        or next(iter(item)) not in ("circle", "polygon")
    ):
        raise ScenarioError(
            f"{where}: field '{path}': expected {{circle: ...}} or {{polygon: ...}}"
        )
    kind = next(iter(item))
    f = Fields(item[kind], where, f"{path}.{kind}")
    motion_keys = {"velocity", "waypoints", "speed", "start_time", "loop"}
    if kind == "circle":
        f.known({"center", "radius"} | motion_keys)
        cx, cy = f.vector("center", 2)
        return Circle((cx, cy), f.number("radius", positive=True), _motion(f))
    f.known({"vertices"} | motion_keys)
    verts = f.data.get("vertices")
    if not isinstance(verts, list) or len(verts) < 3:
        raise f.fail("vertices", "expected a list of at least 3 [x, y] corners")
    sub = Fields({f"{i}": v for i, v in enumerate(verts)}, where, f.name("vertices"))
    corners = tuple(tuple(sub.vector(f"{i}", 2)) for i in range(len(verts)))
    return Polygon(corners, _motion(f))  # type: ignore[arg-type]


def make_user(f: Fields) -> User:
    """A user model from its mapping (``type`` and the model's fields; ``noise``, ``tremor``)."""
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
        sub = Fields({f"{i}": e for i, e in enumerate(tl)}, f.where, f.name("timeline"))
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
            in degrees (``phi_limit_deg``, ``gamma_limit_deg``); ``map`` (see :func:`uses_map`)
            is for the simulator.
        chair: The chair.
        where: File name for error messages.

    Returns:
        The coordinator.

    Raises:
        ScenarioError: A field is unknown or invalid, or the backend cannot be made.
    """
    f = Fields(spec, where, "coordinator")
    kind = f.string("type", "qp", ("paper", "qp"))
    paper_keys = {"type", "delta", "phi_limit_deg", "gamma_limit_deg", "map"}
    f.boolean("map", False)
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


def check_clear(
    f: Fields,
    grid: OccupancyGrid,
    chair: ChairParams,
    start: tuple[float, float, float],
    goal: tuple[float, float] | None,
    obstacles: list[Circle | Polygon],
) -> None:
    """Refuse a start whose disc overlaps a wall or an obstacle, or a goal inside an obstacle.

    Raises:
        ScenarioError: Naming ``start`` or ``goal`` and what it is inside.
    """
    q0 = ChairState(*start).q(chair.d)
    cell = grid.world_to_cell(q0.reshape(1, 2))
    if not bool(grid.contains(cell)[0]):
        raise f.fail("start", f"q = {tuple(q0.round(3))} lies outside the map")
    wall = nearest_wall_point(grid, q0, chair.radius)
    if wall is not None and float(np.hypot(*(wall - q0))) < chair.radius:
        raise f.fail(
            "start",
            f"the chair's disc (radius {chair.radius} m round q = {tuple(q0.round(3))}) "
            f"overlaps a wall at {tuple(wall.round(3))}",
        )
    for i, ob in enumerate(obstacles):
        if obstacle_distance(ob, q0, 0.0) < chair.radius:
            raise f.fail(
                "start", f"the chair's disc at q = {tuple(q0.round(3))} overlaps obstacles[{i}]"
            )
        static = isinstance(ob.motion, Static)
        if static and goal is not None and obstacle_distance(ob, goal, 0.0) < chair.radius:
            raise f.fail("goal", f"the chair's disc at the goal {goal} overlaps obstacles[{i}]")


def social_walkers(
    obstacles: list[Circle | Polygon],
) -> tuple[list[Circle | Polygon], list[Person]]:
    """Circles that walk along waypoints (and do not loop) as social-force people instead.

    Returns:
        The other obstacles, and the people (start at the circle's centre, the waypoints as
        world points, the same speed, radius and start time).
    """
    rest: list[Circle | Polygon] = []
    people: list[Person] = []
    for ob in obstacles:
        m = ob.motion
        if isinstance(ob, Circle) and isinstance(m, Waypoints) and not m.loop and m.points:
            goals = tuple((ob.center[0] + dx, ob.center[1] + dy) for dx, dy in m.points)
            people.append(Person(ob.center, goals, m.speed, ob.radius, m.start_time))
        else:
            rest.append(ob)
    return rest, people


def make_people(f: Fields) -> tuple[tuple[Person, ...], float]:
    """People from ``{inattentive: share, walkers: [{start, waypoints, speed, ...}]}``.

    With ``social_waypoints: true`` the caller also turns the scenario's walking circles into
    people (:func:`social_walkers`).
    """
    f.known({"inattentive", "walkers", "social_waypoints"})
    share = f.number("inattentive", 0.0, minimum=0.0)
    if share > 1.0:
        raise f.fail("inattentive", f"expected a share in [0, 1], got {share}")
    raw = f.data.get("walkers", []) or []
    if not isinstance(raw, list):
        raise f.fail("walkers", "expected a list")
    people = []
    for i, item in enumerate(raw):
        w = Fields(item, f.where, f.name(f"walkers[{i}]"))
        w.known({"start", "waypoints", "speed", "radius", "start_time", "attentive"})
        pts = w.data.get("waypoints")
        if not isinstance(pts, list) or not pts:
            raise w.fail("waypoints", "expected a list of [x, y] points")
        sub = Fields({f"{k}": p for k, p in enumerate(pts)}, f.where, w.name("waypoints"))
        goals = tuple((v[0], v[1]) for v in (sub.vector(f"{k}", 2) for k in range(len(pts))))
        sx, sy = w.vector("start", 2)
        attentive = w.boolean("attentive", True) if "attentive" in w.data else None
        people.append(
            Person(
                (sx, sy),
                goals,
                w.number("speed", 1.0, positive=True),
                w.number("radius", 0.25, positive=True),
                w.number("start_time", 0.0, minimum=0.0),
                attentive,
            )
        )
    return tuple(people), share
