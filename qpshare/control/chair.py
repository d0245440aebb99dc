"""The chair: parameters, state, the map J(θ) of Eq. 2, exact unicycle integration, limits.

The chair is a differential-drive (unicycle) vehicle, Eq. 1 of the paper, whose wheel-axle midpoint
is at (x, y) with heading θ.  The controlled point q lies a distance d ahead of the axle, so
``q̇ = J(θ) ν`` with ``ν = (v, ω)`` (Eq. 2); J is invertible whenever d ≠ 0, which lets every
coordinator think in terms of the velocity u of q.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qpshare.errors import InputError

__all__ = [
    "ChairParams",
    "ChairState",
    "J",
    "J_inv",
    "apply_limits",
    "axle_from_sensor",
    "integrate",
]


@dataclass(frozen=True)
class ChairParams:
    """Geometry and limits of an indoor power wheelchair.

    The defaults describe a compact indoor chair (about 0.62 m wide): the disc of radius 0.35 m
    around q covers its width with a little margin and still passes a 0.9 m doorway, the
    narrowest door a wheelchair is expected to use.  Power chairs reach about 6 km/h
    (1.7 m/s); indoors under shared control they are driven at walking pace or slower, so
    ``v_max`` is 0.8 m/s.  The turn rate and acceleration limits are those at which a seated user
    is comfortable (about 0.1 g forward, 1.2 rad/s turning).

    Attributes:
        radius: ρ, radius of the disc centred at q that stands for the chair [m].
        d: Distance of q ahead of the wheel axle [m]; must not be zero.
        v_max: Largest forward or reverse speed |v| [m/s].
        omega_max: Largest turn rate |ω| [rad/s].
        a_max: Largest change of v per second [m/s²].
        alpha_max: Largest change of ω per second [rad/s²].
        laser_offset: Distance of the front laser ahead of the axle [m].
    """

    radius: float = 0.35
    d: float = 0.25
    v_max: float = 0.8
    omega_max: float = 1.2
    a_max: float = 1.0
    alpha_max: float = 3.0
    laser_offset: float = 0.45

    def __post_init__(self) -> None:
        for name in ("radius", "v_max", "omega_max", "a_max", "alpha_max"):
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0.0:
                raise ValueError(
                    f"ChairParams.{name}: expected a finite positive number, got {value}"
                )
        if not math.isfinite(self.d) or self.d == 0.0:
            raise ValueError(f"ChairParams.d: expected a finite non-zero number, got {self.d}")
        if not math.isfinite(self.laser_offset):
            raise ValueError(
                f"ChairParams.laser_offset: expected a finite number, got {self.laser_offset}"
            )


def J(theta: float, d: float) -> NDArray[np.float64]:  # noqa: N802
    """The matrix of Eq. 2, mapping ν = (v, ω) to the velocity of q.

    Args:
        theta: Heading θ [rad].
        d: Offset of q ahead of the axle [m].

    Returns:
        2 x 2 array ``[[cos θ, -d sin θ], [sin θ, d cos θ]]``.
    """
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -d * s], [s, d * c]])


def J_inv(theta: float, d: float) -> NDArray[np.float64]:  # noqa: N802
    """Inverse of :func:`J`, mapping the velocity u of q to ν = (v, ω).

    Args:
        theta: Heading θ [rad].
        d: Offset of q ahead of the axle [m]; non-zero.

    Returns:
        2 x 2 array ``[[cos θ, sin θ], [-sin θ / d, cos θ / d]]``.
    """
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, s], [-s / d, c / d]])


@dataclass
class ChairState:
    """Pose and velocity of the chair.

    Attributes:
        x: Axle midpoint x [m].
        y: Axle midpoint y [m].
        theta: Heading [rad].
        v: Forward speed [m/s].
        omega: Turn rate [rad/s].
    """

    x: float
    y: float
    theta: float
    v: float = 0.0
    omega: float = 0.0

    def q(self, d: float) -> NDArray[np.float64]:
        """The controlled point, a distance d ahead of the axle [m]."""
        return np.array([self.x + d * math.cos(self.theta), self.y + d * math.sin(self.theta)])

    @property
    def pose(self) -> NDArray[np.float64]:
        """(x [m], y [m], θ [rad])."""
        return np.array([self.x, self.y, self.theta])

    @property
    def nu(self) -> NDArray[np.float64]:
        """(v [m/s], ω [rad/s])."""
        return np.array([self.v, self.omega])

    @classmethod
    def from_q(cls, q: ArrayLike, theta: float, d: float) -> ChairState:
        """The state at rest whose controlled point is q.

        Args:
            q: Controlled point (x, y) [m].
            theta: Heading [rad].
            d: Offset of q ahead of the axle [m].

        Returns:
            The state.
        """
        qx, qy = np.asarray(q, dtype=float).reshape(2)
        return cls(qx - d * math.cos(theta), qy - d * math.sin(theta), theta)


def integrate(pose: ArrayLike, nu: ArrayLike, dt: float) -> NDArray[np.float64]:
    """Exact unicycle motion over dt at constant ν: a circular arc, or a segment when ω = 0.

    Args:
        pose: (x [m], y [m], θ [rad]) of the axle.
        nu: (v [m/s], ω [rad/s]).
        dt: Duration [s].

    Returns:
        The pose after dt; θ wrapped to (−π, π].
    """
    x, y, th = np.asarray(pose, dtype=float).reshape(3)
    v, w = np.asarray(nu, dtype=float).reshape(2)
    dth = w * dt
    if abs(dth) < 1e-9:
        # second-order series of the arc: exact to rounding for such small turns
        mid = th + 0.5 * dth
        x += v * dt * math.cos(mid)
        y += v * dt * math.sin(mid)
    else:
        r = v / w
        x += r * (math.sin(th + dth) - math.sin(th))
        y -= r * (math.cos(th + dth) - math.cos(th))
    th = math.atan2(math.sin(th + dth), math.cos(th + dth))
    return np.array([x, y, th])


def apply_limits(
    nu: ArrayLike, previous: ArrayLike, params: ChairParams, dt: float
) -> NDArray[np.float64]:
    """What the motor controller executes: ν clipped to the speed and acceleration limits.

    A command that is not finite is a stop: (0, 0), reached within the acceleration limits (from
    rest when the previous ν is not finite either).

    Args:
        nu: Commanded (v, ω).
        previous: (v, ω) of the previous tick.
        params: The chair.
        dt: Tick [s], positive.

    Returns:
        The executed (v, ω), finite and within the chair's limits.

    Raises:
        InputError: dt is not a positive number, or nu or previous is not a 2-vector.
    """
    if not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0.0):
        raise InputError(f"dt: expected a positive number of seconds, got {dt!r}")
    try:
        v, w = np.asarray(nu, dtype=float).reshape(2)
        pv, pw = np.asarray(previous, dtype=float).reshape(2)
    except (TypeError, ValueError) as exc:
        raise InputError(f"nu, previous: expected two (v, ω) pairs ({exc})") from None
    if not (math.isfinite(pv) and math.isfinite(pw)):
        pv = pw = 0.0
    if not (math.isfinite(v) and math.isfinite(w)):
        v = w = 0.0
    v = min(max(v, pv - params.a_max * dt), pv + params.a_max * dt)
    w = min(max(w, pw - params.alpha_max * dt), pw + params.alpha_max * dt)
    v = min(max(v, -params.v_max), params.v_max)
    w = min(max(w, -params.omega_max), params.omega_max)
    return np.array([v, w])


def axle_from_sensor(
    sensor_pose: ArrayLike,
    params: ChairParams,
    mount: tuple[float, float, float] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The axle's pose and the controlled point q from the world pose of a sensor on the chair.

    A recording gives the pose of its laser (a CARMEN ``FLASER`` line, a ROS TF chain to the
    laser's frame); the coordinators need the axle's heading and q.

    Args:
        sensor_pose: World pose of the sensor (x [m], y [m], heading [rad]).
        params: The chair (d; ``laser_offset`` when no mount is given).
        mount: The sensor's pose in the axle's frame (ahead [m], left [m], yaw [rad]);
            ``(params.laser_offset, 0, 0)`` by default.

    Returns:
        ``(pose, q)``: the axle's (x [m], y [m], θ [rad]), θ wrapped to (−π, π], and q (2,) [m].
    """
    sx, sy, sth = np.asarray(sensor_pose, dtype=float).reshape(3)
    ahead, left, yaw = (params.laser_offset, 0.0, 0.0) if mount is None else mount
    th = math.atan2(math.sin(sth - yaw), math.cos(sth - yaw))
    c, s = math.cos(th), math.sin(th)
    x = sx - c * ahead + s * left
    y = sy - s * ahead - c * left
    return np.array([x, y, th]), np.array([x + params.d * c, y + params.d * s])
