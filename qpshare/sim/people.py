"""Simulated people who walk to their goals and avoid the chair, each other and the walls.

The social-force model of Helbing and Molnár (Phys. Rev. E 51, 4282, 1995).  Each person α
has a desired speed v⁰ toward its next waypoint e_α and accelerates as

    dv_α/dt = (v⁰ e_α − v_α)/τ + Σ_β w f_αβ + Σ_B f_αB,

with the repulsion of another body β (another person, the chair) the gradient of an
exponential potential of the semi-minor axis b of an ellipse that stretches along β's motion,

    f_αβ = −∇_r V₀ exp((ρ_αβ − b)/σ),   2b = √((|r| + |r − Δs e_β|)² − Δs²),

where r = r_α − r_β, Δs = |v_β| Δt (the step β makes in Δt) and ρ_αβ the sum of the two radii
(so V₀ is the potential at contact: Helbing–Molnár's V₀ for points scaled by exp(ρ_αβ/σ)); and
the repulsion of the walls ``f_αB = −∇ U₀ exp(−d_αB/R)`` with d_αB the distance from the
person's centre to the nearest wall, as in the paper.
A body behind the person (outside the field of view 2φ) weighs ``c`` < 1.  Speeds are capped
at ``max_speed_factor`` v⁰ and accelerations at ``max_accel``.

A person who is not walking (before the start time, or after the last waypoint) stands: the
walls' repulsion acts on them only against motion toward the wall.  Without that, the walls of
the model push a standing person off at up to ``max_speed_factor`` v⁰ (a centre 0.3 m from a
wall feels 11 m/s²), and a person who has just arrived beside the chair's way walks back into it.

An inattentive person (a share of them, drawn per episode) does not avoid the chair or other
people, only the walls: those are the ones who walk into a stopped chair.

Why written here and not taken from a package: ``pysocialforce`` (PyPI, last release 2020)
is unmaintained and brings its own scene and obstacle format; ``socialforce`` needs PyTorch;
JuPedSim (maintained) is a full simulator with its own polygon geometry and clock, into which
a chair driven by our coordinators and occupancy-grid walls do not fit without a large adapter.
The model itself is a few lines of numpy.
"""

from __future__ import annotations

import math
import weakref
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from qpshare.planning.grid import OccupancyGrid
from qpshare.sim.world import Circle, Tracked

__all__ = ["Body", "Crowd", "Person", "SocialForce", "pair_force", "wall_force"]


@dataclass(frozen=True)
class SocialForce:
    """Parameters of the model (Helbing and Molnár's values where they give one).

    Attributes:
        tau: Relaxation time τ toward the desired velocity [s].
        v0_potential: V₀, the potential of another body at contact [m²/s²].
        sigma: σ, its range [m].
        step_time: Δt of the ellipse: how far ahead another's motion counts [s].
        u0: U₀, the potential of a wall at contact [m²/s²].
        wall_range: R, its range [m].
        view_half_angle: φ, half the field of view [rad].
        behind_weight: c, the weight of a body outside the field of view.
        max_speed_factor: Speeds are capped at this times the desired speed.
        max_accel: Accelerations are capped at this [m/s²]: a person starts, stops and swerves
            at a few m/s², while the walls' exponential at 5 cm from one gives 17 m/s².
        substep: Integration step [s].
    """

    tau: float = 0.5
    v0_potential: float = 2.1
    sigma: float = 0.3
    step_time: float = 2.0
    u0: float = 10.0
    wall_range: float = 0.2
    view_half_angle: float = math.radians(100.0)
    behind_weight: float = 0.5
    max_speed_factor: float = 1.3
    max_accel: float = 3.0
    substep: float = 0.01


@dataclass(frozen=True)
class Body:
    """Another body as a person sees it: position [m], velocity [m/s], radius [m]."""

    position: tuple[float, float]
    velocity: tuple[float, float]
    radius: float


def pair_force(
    r: ArrayLike, v_other: ArrayLike, contact: float, params: SocialForce
) -> NDArray[np.float64]:
    """f_αβ, the repulsion of body β on person α [m/s²].

    Args:
        r: r_α − r_β, from β to α [m].
        v_other: β's velocity [m/s].
        contact: ρ_αβ, the sum of the two radii [m].
        params: The model.

    Returns:
        The force per unit mass (2,).
    """
    r = np.asarray(r, dtype=float).reshape(2)
    v = np.asarray(v_other, dtype=float).reshape(2)
    speed = math.hypot(v[0], v[1])
    step = speed * params.step_time
    a = math.hypot(r[0], r[1])
    if a == 0.0:
        return np.zeros(2)
    e = v / speed if speed > 0.0 else np.zeros(2)
    rs = r - step * e
    c = math.hypot(rs[0], rs[1])
    two_b = math.sqrt(max((a + c) ** 2 - step**2, 0.0))
    b = 0.5 * two_b
    # on β's path within its step b is 0 and its gradient unbounded: cap it (1 mm floor)
    toward = r / a + (rs / c if c > 0.0 else r / a)
    grad_b = (a + c) * toward / (2.0 * max(two_b, 1e-3))
    out: NDArray[np.float64] = (
        params.v0_potential / params.sigma * math.exp((contact - b) / params.sigma) * grad_b
    )
    return out


def wall_force(distance: float, normal: ArrayLike, params: SocialForce) -> NDArray[np.float64]:
    """f_αB of a wall ``distance`` [m] from the person's centre [m/s²].

    The unit ``normal`` points from the wall to the person.
    """
    n = np.asarray(normal, dtype=float).reshape(2)
    out: NDArray[np.float64] = (
        params.u0 / params.wall_range * math.exp(-distance / params.wall_range) * n
    )
    return out


@dataclass(frozen=True)
class Person:
    """A person who walks through waypoints.

    Attributes:
        start: Position at t = 0 [m].
        waypoints: World points to walk to in turn; the person stops at the last [m].
        speed: Desired speed v⁰ [m/s].
        radius: Radius of the body [m].
        start_time: When the walk begins [s].
        attentive: Whether this person avoids the chair and others; None draws it per episode
            from the crowd's ``inattentive`` share.
    """

    start: tuple[float, float]
    waypoints: tuple[tuple[float, float], ...]
    speed: float = 1.0
    radius: float = 0.25
    start_time: float = 0.0
    attentive: bool | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.speed) and self.speed > 0.0):
            raise ValueError(f"Person.speed: expected a positive number, got {self.speed}")
        if not (math.isfinite(self.radius) and self.radius > 0.0):
            raise ValueError(f"Person.radius: expected a positive number, got {self.radius}")


_WALL_FIELDS: OrderedDict[
    int, tuple[weakref.ref[OccupancyGrid], NDArray[np.float64], NDArray[np.int64]]
] = OrderedDict()
_WALL_FIELDS_KEPT = 8


def _wall_field(grid: OccupancyGrid) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Distance to the nearest wall cell [m] and that cell's index, per cell of ``grid``.

    One distance transform per grid: a crowd is built for every episode, the grid of a scenario
    is the same one each time (the last few grids' fields are kept, read-only).
    """
    key = id(grid)
    kept = _WALL_FIELDS.get(key)
    if kept is not None and kept[0]() is grid:
        _WALL_FIELDS.move_to_end(key)
        return kept[1], kept[2]
    dist, idx = ndimage.distance_transform_edt(~grid.occupied, return_indices=True)
    dist = dist * grid.resolution
    dist.flags.writeable = False
    idx.flags.writeable = False
    _WALL_FIELDS[key] = (weakref.ref(grid), dist, idx)
    while len(_WALL_FIELDS) > _WALL_FIELDS_KEPT:
        _WALL_FIELDS.popitem(last=False)
    return dist, idx


def _clip_lengths(vectors: NDArray[np.float64], limit: float | NDArray[np.float64]) -> None:
    """Shorten, in place, each row of ``vectors`` (n, 2) longer than ``limit`` (one, or per row)."""
    length = np.hypot(*vectors.T) if len(vectors) else np.zeros(0)
    over = length > limit
    vectors[over] *= (np.broadcast_to(limit, length.shape)[over] / length[over])[:, None]


@dataclass
class Crowd:
    """People moved by the social force; their bodies are :class:`Circle` obstacles of a world.

    Put :attr:`obstacles` into the :class:`~qpshare.sim.world.World`, then call :meth:`reset` at
    the start of an episode and :meth:`step` after each tick of the chair (the simulator does
    both when given the crowd).

    Attributes:
        people: The people.
        grid: Walls they avoid; None: no walls.
        params: The model.
        inattentive: Share of people (those with ``attentive=None``) who do not avoid.
        arrive: Distance at which a waypoint counts as reached [m].
    """

    people: Sequence[Person]
    grid: OccupancyGrid | None = None
    params: SocialForce = field(default_factory=SocialForce)
    inattentive: float = 0.0
    arrive: float = 0.3

    def __post_init__(self) -> None:
        if not 0.0 <= self.inattentive <= 1.0:
            raise ValueError(
                f"Crowd.inattentive: expected a share in [0, 1], got {self.inattentive}"
            )
        self._motions = [Tracked(p.start) for p in self.people]
        self.obstacles = tuple(
            Circle(p.start, p.radius, m) for p, m in zip(self.people, self._motions, strict=True)
        )
        self._walls: tuple[NDArray[np.float64], NDArray[np.int64]] | None = None
        if self.grid is not None:
            self._walls = _wall_field(self.grid)
            yaw = self.grid.origin[2]
            self._rot = np.array(
                [[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]], dtype=float
            )
        self.reset(None)

    def reset(self, rng: np.random.Generator | None) -> None:
        """Everyone back at the start, at rest; attentiveness drawn from ``rng``."""
        n = len(self.people)
        self.position = np.array([p.start for p in self.people], dtype=float).reshape(n, 2)
        self.velocity = np.zeros((n, 2))
        self._next = np.zeros(n, dtype=int)
        draws = rng.random(n) if rng is not None else np.ones(n)
        chosen = [
            p.attentive if p.attentive is not None else bool(u >= self.inattentive)
            for p, u in zip(self.people, draws, strict=True)
        ]
        self.attentive = np.array(chosen, dtype=bool).reshape(n)
        for m in self._motions:
            m.clear()

    def _wall(self, p: NDArray[np.float64], radius: float) -> NDArray[np.float64]:
        if self._walls is None or self.grid is None:
            return np.zeros(2)
        dist, idx = self._walls
        grid = self.grid
        gx, gy = grid.point_to_grid(float(p[0]), float(p[1]))
        row, col = math.floor(gy), math.floor(gx)
        rows, cols = grid.shape
        if not (0 <= row < rows and 0 <= col < cols):
            return np.zeros(2)
        if dist[row, col] > 5.0 * self.params.wall_range + radius + 1.0:
            return np.zeros(2)
        # the wall cell's centre, as OccupancyGrid.cell_to_world computes it
        res = grid.resolution
        ox, oy, _ = grid.origin
        cx, cy = (float(idx[1, row, col]) + 0.5) * res, (float(idx[0, row, col]) + 0.5) * res
        c, s = self._rot[0, 0], self._rot[1, 0]
        centre = np.array([ox + c * cx - s * cy, oy + s * cx + c * cy])
        # the nearest point of that wall cell's square: its centre clamped toward p
        rot = self._rot
        half = 0.5 * res
        wall = centre + rot @ np.clip(rot.T @ (p - centre), -half, half)
        away = p - wall
        d = math.hypot(away[0], away[1])
        if d == 0.0:
            return np.zeros(2)
        return wall_force(d, away / d, self.params)

    def acceleration(self, t: float, others: Sequence[Body]) -> NDArray[np.float64]:
        """dv/dt of everyone at time t, with the chair and other bodies ``others`` [m/s²]."""
        prm = self.params
        n = len(self.people)
        acc = np.zeros((n, 2))
        cos_view = math.cos(prm.view_half_angle)
        everyone = self.bodies()  # where they all are at t, for each one's neighbours
        for i, person in enumerate(self.people):
            p, v = self.position[i], self.velocity[i]
            desired = np.zeros(2)
            wall = self._wall(p, person.radius)
            if t >= person.start_time and self._next[i] < len(person.waypoints):
                to_goal = np.asarray(person.waypoints[self._next[i]], dtype=float) - p
                dist = math.hypot(to_goal[0], to_goal[1])
                if dist > 0.0:
                    desired = person.speed * to_goal / dist
            elif float(wall @ v) >= 0.0:
                wall = np.zeros(2)  # a wall stops a standing person, it does not set one walking
            acc[i] = (desired - v) / prm.tau + wall
            if not self.attentive[i]:
                continue
            speed = math.hypot(v[0], v[1])
            e = v / speed if speed > 0.0 else desired / max(math.hypot(*desired), 1e-12)
            bodies = [b for j, b in enumerate(everyone) if j != i] + list(others)
            for body in bodies:
                r = p - np.asarray(body.position)
                f = pair_force(r, body.velocity, person.radius + body.radius, prm)
                norm = math.hypot(f[0], f[1])
                seen = norm == 0.0 or float(e @ -f) >= norm * cos_view
                acc[i] += f if seen else prm.behind_weight * f
        return acc

    def step(self, t: float, dt: float, others: Sequence[Body] = ()) -> None:
        """Move everyone from t to t + dt and record where they are.

        Args:
            t: Time at the start of the step [s].
            dt: Step [s].
            others: Bodies the people avoid besides each other (the chair) [m, m/s].
        """
        k = max(1, math.ceil(dt / self.params.substep - 1e-9))
        h = dt / k
        cap = np.array([self.params.max_speed_factor * p.speed for p in self.people])
        for s in range(k):
            acc = self.acceleration(t + s * h, others)
            _clip_lengths(acc, self.params.max_accel)
            self.velocity += h * acc
            _clip_lengths(self.velocity, cap)
            self.position += h * self.velocity
        for i, person in enumerate(self.people):
            if self._next[i] < len(person.waypoints):
                goal = np.asarray(person.waypoints[self._next[i]], dtype=float)
                if math.hypot(*(goal - self.position[i])) <= self.arrive:
                    self._next[i] += 1
            self._motions[i].record(t + dt, self.position[i], self.velocity[i])

    def bodies(self) -> list[Body]:
        """Everyone as bodies, for another crowd or a tracker."""
        return [
            Body((*self.position[i],), (*self.velocity[i],), p.radius)
            for i, p in enumerate(self.people)
        ]
