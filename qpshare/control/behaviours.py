"""Reactive behaviours as barrier constraints: ``g(q, p) <= 0`` gives ``∇g·u <= −α g − ∂g/∂p ṗ``.

A behaviour names what it wants as inequalities ``g(q, p) <= 0`` of the controlled point q and
parameters p that it reads off the tick (a companion's position, a leader's pose, the corridor walls
seen by the laser), together with their rates ṗ.  :func:`~qpshare.control.constraints.barrier_rows`
turns them into rows; the rows carry a finite slack weight, so when they conflict with the obstacle
rows the behaviour gives way and the coordinator reports by how much.

Every behaviour here is written twice: by hand (:meth:`BarrierBehaviour.evaluate` in numpy) and
symbolically (:meth:`BarrierBehaviour.symbolic`, the same g as a CasADi expression, its gradient by
automatic differentiation; see :mod:`qpshare.control.symbolic`).  The tests check that both give the
same rows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray

from qpshare.control.barrier import BarrierBehaviour, Evaluation, Parameters, check_gain_weight
from qpshare.control.constraints import DEFAULT_SLACK_WEIGHT
from qpshare.control.tick import Tick

if TYPE_CHECKING:
    from qpshare.control.symbolic import SymbolicConstraint


__all__ = [
    "BarrierBehaviour",
    "CorridorCentering",
    "DistanceBand",
    "Formation",
    "Walls",
    "fit_walls",
]


@dataclass(frozen=True)
class DistanceBand(BarrierBehaviour):
    """Keep q within ``[d_min, d_max]`` of a moving companion (a person beside the chair).

    ``g = (‖q − p‖ − d_max, d_min − ‖q − p‖)`` with p the companion's position, ṗ its velocity.

    Attributes:
        companion: Name of the tracked agent.
        d_min: Smallest distance from q to the companion's centre [m].
        d_max: Largest distance [m].
        gain: Barrier gain α [1/s].
        weight: Slack weight of the rows.
        name: Row label.
    """

    companion: str
    d_min: float
    d_max: float
    gain: float = 1.0
    weight: float = DEFAULT_SLACK_WEIGHT
    name: str = "companion"

    def __post_init__(self) -> None:
        if not (0.0 <= self.d_min < self.d_max < math.inf):
            raise ValueError(
                f"DistanceBand: need 0 <= d_min < d_max, got {self.d_min}, {self.d_max}"
            )
        check_gain_weight(self.gain, self.weight)

    def parameters(self, tick: Tick) -> Parameters | None:
        """The companion's position and velocity, or None when it is not tracked."""
        a = tick.agent(self.companion)
        return None if a is None else (a.position, a.velocity)

    def evaluate(
        self, q: NDArray[np.float64], p: NDArray[np.float64], p_dot: NDArray[np.float64]
    ) -> Evaluation:
        """Values g, gradients ∇_q g and rates ∂g/∂p ṗ (see the class)."""
        e = q - p
        d = math.hypot(e[0], e[1])
        n = e / d if d > 0.0 else np.full(2, np.nan)
        closing = float(n @ p_dot)
        return (
            np.array([d - self.d_max, self.d_min - d]),
            np.stack([n, -n]),
            np.array([-closing, closing]),
        )

    def symbolic(self) -> SymbolicConstraint:
        """The same band in CasADi."""
        import casadi as ca

        from qpshare.control.symbolic import SymbolicConstraint

        q, p = ca.SX.sym("q", 2), ca.SX.sym("p", 2)
        d = ca.norm_2(q - p)
        return SymbolicConstraint(
            self.name,
            ca.vertcat(d - self.d_max, self.d_min - d),
            q,
            p,
            self.parameters,
            self.gain,
            self.weight,
        )


@dataclass(frozen=True)
class Formation(BarrierBehaviour):
    """Hold q within ``tolerance`` of a desired offset from another chair (the leader).

    The desired point is ``q* = p + R(θ) o`` with p and θ the leader's controlled point and
    heading, o the offset in the leader's frame (``frame="leader"``), or ``q* = p + o`` with o
    in the world frame (``frame="world"``).  ``g = (‖q − q*‖² − tol²) / (2 tol)``: zero on the
    tolerance circle, with a unit gradient there and a smooth one everywhere.

    Attributes:
        leader: Name of the tracked chair.
        offset: o (forward, left) in the leader's frame, or (x, y) in the world frame [m].
        tolerance: Radius of the tolerance circle [m].
        frame: "leader" or "world".
        gain: Barrier gain α [1/s].
        weight: Slack weight of the row.
        name: Row label.
    """

    leader: str
    offset: tuple[float, float]
    tolerance: float = 0.3
    frame: Literal["leader", "world"] = "leader"
    gain: float = 1.0
    weight: float = DEFAULT_SLACK_WEIGHT
    name: str = "formation"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.tolerance) and self.tolerance > 0.0):
            raise ValueError(
                f"Formation.tolerance: expected a positive distance, got {self.tolerance}"
            )
        if self.frame not in ("leader", "world"):
            raise ValueError(f"Formation.frame: expected 'leader' or 'world', got {self.frame!r}")
        check_gain_weight(self.gain, self.weight)

    def parameters(self, tick: Tick) -> Parameters | None:
        """The leader's (x, y, θ) and their rates, or None when it is not tracked."""
        a = tick.agent(self.leader)
        if a is None:
            return None
        return (
            np.array([a.position[0], a.position[1], a.heading]),
            np.array([a.velocity[0], a.velocity[1], a.omega]),
        )

    def target(self, p: NDArray[np.float64]) -> NDArray[np.float64]:
        """The desired point q* (2,) or (n, 2) for the leader's (x, y, θ) (3,) or (n, 3) [m]."""
        o = np.asarray(self.offset, dtype=float)
        if self.frame == "world":
            out: NDArray[np.float64] = p[..., :2] + o
            return out
        c, s = np.cos(p[..., 2]), np.sin(p[..., 2])
        out = p[..., :2] + np.stack([c * o[0] - s * o[1], s * o[0] + c * o[1]], axis=-1)
        return out

    def evaluate(
        self, q: NDArray[np.float64], p: NDArray[np.float64], p_dot: NDArray[np.float64]
    ) -> Evaluation:
        """Values g, gradients ∇_q g and rates ∂g/∂p ṗ (see the class)."""
        tol = self.tolerance
        target = self.target(p)
        e = q - target
        target_rate = p_dot[:2].copy()
        if self.frame == "leader":
            turned = target - p[:2]  # the offset as the leader's heading turns it
            target_rate += p_dot[2] * np.array([-turned[1], turned[0]])
        grad = e / tol
        return (
            np.array([(float(e @ e) - tol * tol) / (2.0 * tol)]),
            grad.reshape(1, 2),
            np.array([-float(grad @ target_rate)]),
        )

    def symbolic(self) -> SymbolicConstraint:
        """The same formation in CasADi."""
        import casadi as ca

        from qpshare.control.symbolic import SymbolicConstraint

        q, p = ca.SX.sym("q", 2), ca.SX.sym("p", 3)
        ox, oy = self.offset
        if self.frame == "leader":
            c, s = ca.cos(p[2]), ca.sin(p[2])
            target = p[:2] + ca.vertcat(c * ox - s * oy, s * ox + c * oy)
        else:
            target = p[:2] + ca.vertcat(ox, oy)
        e = q - target
        tol = self.tolerance
        g = (ca.dot(e, e) - tol * tol) / (2.0 * tol)
        return SymbolicConstraint(self.name, g, q, p, self.parameters, self.gain, self.weight)


@dataclass(frozen=True)
class Walls:
    """The two walls of a corridor as lines ``n·x = c``, each n the unit normal toward q.

    Attributes:
        left_normal: n of the left wall (2,).
        left_offset: c of the left wall [m].
        right_normal: n of the right wall (2,).
        right_offset: c of the right wall [m].
    """

    left_normal: NDArray[np.float64]
    left_offset: float
    right_normal: NDArray[np.float64]
    right_offset: float

    def distances(self, q: NDArray[np.float64]) -> tuple[float, float]:
        """Distance from q to the left and the right wall [m]."""
        return (
            float(self.left_normal @ q) - self.left_offset,
            float(self.right_normal @ q) - self.right_offset,
        )

    def vector(self) -> NDArray[np.float64]:
        """(n_L, c_L, n_R, c_R) as one parameter vector (6,)."""
        return np.array(
            [*self.left_normal, self.left_offset, *self.right_normal, self.right_offset]
        )


def _fit_line(
    points: NDArray[np.float64], q: NDArray[np.float64], inlier: float, support: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], float] | None:
    """Total least squares line through points: (direction, normal toward q, offset c).

    Fitted twice, the second time without the points further than ``inlier`` from the first
    line; None unless at least a fraction ``support`` of the points lies within ``inlier`` of
    the result (the points are not one straight wall).
    """
    kept = points
    for _ in range(2):
        centre = kept.mean(axis=0)
        d = kept - centre
        sxx, syy, sxy = float(d[:, 0] @ d[:, 0]), float(d[:, 1] @ d[:, 1]), float(d[:, 0] @ d[:, 1])
        angle = 0.5 * math.atan2(2.0 * sxy, sxx - syy)  # major axis of the 2x2 scatter
        direction = np.array([math.cos(angle), math.sin(angle)])
        normal = np.array([-direction[1], direction[0]])
        near = np.abs((points - centre) @ normal) <= inlier
        if near.sum() < 3:
            return None
        kept = points[near]
    if near.mean() < support:
        return None
    if normal @ (q - centre) < 0.0:
        normal = -normal
    return direction, normal, float(normal @ centre)


def fit_walls(
    points: NDArray[np.float64],
    q: NDArray[np.float64],
    theta: float,
    window: float = 1.0,
    max_width: float = 2.0,
    min_points: int = 6,
    max_angle: float = math.radians(25.0),
    inlier: float = 0.08,
    support: float = 0.7,
) -> Walls | None:
    """The corridor's walls from the sensed returns beside the chair, or None if not a corridor.

    The returns within ``window`` ahead or behind q and within ``max_width`` to its left (right)
    are fitted with a line (total least squares, refitted once without outliers); most of them
    must lie on it, and both lines must run within ``max_angle`` of the heading.

    Args:
        points: Returns (k, 2) [m].
        q: The controlled point [m].
        theta: Heading [rad].
        window: Half-length of the stretch of wall used, along the heading [m].
        max_width: Largest distance of a wall from q [m].
        min_points: Fewest returns per wall.
        max_angle: Largest angle between a wall and the heading [rad].
        inlier: Largest distance of a return from its wall's line in the refit [m].
        support: Smallest fraction of a side's returns within ``inlier`` of its line.

    Returns:
        The walls, or None where one of them is missing or not along the heading (a doorway, an
        open room, a corner).
    """
    if len(points) < 2 * min_points:
        return None
    h = np.array([math.cos(theta), math.sin(theta)])
    rel = points - q
    along = rel @ h
    across = rel @ np.array([-h[1], h[0]])
    near = np.abs(along) <= window
    lines = []
    for side in (across > 0.0, across < 0.0):
        mask = near & side & (np.abs(across) <= max_width)
        if np.count_nonzero(mask) < min_points:
            return None
        line = _fit_line(points[mask], q, inlier, support)
        if line is None:
            return None
        direction, normal, offset = line
        if abs(float(direction @ h)) < math.cos(max_angle):
            return None
        lines.append((normal, offset))
    (nl, cl), (nr, cr) = lines
    return Walls(nl, cl, nr, cr)


@dataclass(frozen=True)
class CorridorCentering(BarrierBehaviour):
    """Stay near the middle of a corridor: ``|e| <= tolerance`` with ``e = (d_L − d_R) / 2``.

    d_L and d_R are the distances to the walls that :func:`fit_walls` finds in the sensed
    returns; where it finds no corridor the behaviour does not apply.

    Attributes:
        tolerance: Largest distance from the centre line [m].
        window: See :func:`fit_walls` [m].
        max_width: See :func:`fit_walls` [m].
        gain: Barrier gain α [1/s].
        weight: Slack weight of the rows.
        name: Row label.
    """

    tolerance: float = 0.15
    window: float = 1.0
    max_width: float = 2.0
    gain: float = 1.0
    weight: float = DEFAULT_SLACK_WEIGHT
    name: str = "corridor"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.tolerance) and self.tolerance > 0.0):
            raise ValueError(f"CorridorCentering.tolerance: expected > 0, got {self.tolerance}")
        check_gain_weight(self.gain, self.weight)

    def walls(self, tick: Tick) -> Walls | None:
        """The walls this tick, or None."""
        return fit_walls(tick.obstacles, tick.q, tick.theta, self.window, self.max_width)

    def parameters(self, tick: Tick) -> Parameters | None:
        """(n_L, c_L, n_R, c_R) of the walls (they stand still), or None outside a corridor."""
        walls = self.walls(tick)
        return None if walls is None else (walls.vector(), np.zeros(6))

    def evaluate(
        self, q: NDArray[np.float64], p: NDArray[np.float64], p_dot: NDArray[np.float64]
    ) -> Evaluation:
        """Values g, gradients ∇_q g and rates ∂g/∂p ṗ (see the class)."""
        nl, nr = p[0:2], p[3:5]
        e = 0.5 * ((float(nl @ q) - p[2]) - (float(nr @ q) - p[5]))
        de = 0.5 * (nl - nr)
        rate = 0.5 * (float(p_dot[0:2] @ q) - p_dot[2] - float(p_dot[3:5] @ q) + p_dot[5])
        return (
            np.array([e - self.tolerance, -e - self.tolerance]),
            np.stack([de, -de]),
            np.array([rate, -rate]),
        )

    def symbolic(self) -> SymbolicConstraint:
        """The same band in CasADi."""
        import casadi as ca

        from qpshare.control.symbolic import SymbolicConstraint

        q, p = ca.SX.sym("q", 2), ca.SX.sym("p", 6)
        e = 0.5 * ((ca.dot(p[0:2], q) - p[2]) - (ca.dot(p[3:5], q) - p[5]))
        g = ca.vertcat(e - self.tolerance, -e - self.tolerance)
        return SymbolicConstraint(self.name, g, q, p, self.parameters, self.gain, self.weight)
