"""One control tick: what it knows, what a coordinator answers, and the tick builder.

:class:`Tick` holds the inputs, :class:`Decision` the answer, and :func:`build_tick` turns raw
inputs into a clean Tick.

The coordinators see a Tick and nothing else, so the same code runs behind the simulator or a
real chair.  The builder is where bad input is caught, each case with one documented reaction.
A *value fault* (a sensor or an estimator handing over NaN, infinity or an old reading) gives a
tick with a flag, never an exception; a *fault* flag (:data:`~qpshare.control.sensing.FAULT_FLAGS`)
stops the chair with :attr:`Mode.FAULT`.  A *programming error* (a wrong type or shape, N×3
returns, a negative ``dt``, a non-finite ``goal_speed``) raises
:class:`~qpshare.errors.InputError` naming the argument.

=============================================  ==============================================
input                                          reaction
=============================================  ==============================================
pose (q or θ) NaN or infinite                  fault: the chair stops (``pose_invalid``)
previous (v, ω) NaN or infinite                fault: the chair stops (``odometry_invalid``)
stick older than ``stick_timeout`` (0.5 s)     fault: the chair stops (``stick_stale``)
a scan older than ``scan_timeout`` (0.3 s)     fault: the chair stops (``scan_stale``)
a scan with too many invalid beams, a          fault: the chair stops (``scan_failed``,
non-finite origin, or nothing seen at all      ``scan_blank``); see :mod:`~qpshare.control.sensing`
invalid beams wide enough to hide an object    rows keep the body out of that sector
                                               (``beams_invalid``, ``unknown_space``)
``-inf`` beams (closer than range_min)         a return at range_min (``beams_too_close``)
joystick NaN or infinite                       no user input this tick (``stick_invalid``)
joystick outside [-1, 1]²                      clipped to the square (``stick_clipped``)
gradient NaN or infinite                       no goal this tick (``gradient_invalid``)
gradient of zero or denormal length            no goal this tick (``at_goal``)
goal_speed above the chair's v_max             v_max (``goal_speed_clipped``)
a return NaN or infinite                       that return is dropped (``returns_dropped``)
a return inside the chair's disc               the chair stops (``return_inside``)
a tracked agent's state NaN or infinite        that agent is unknown this tick
                                               (``agents_dropped``): its behaviours do not apply
=============================================  ==============================================
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from qpshare.control.chair import ChairParams
from qpshare.control.scan import Scan
from qpshare.control.sensing import DEFAULT_POLICY, FAULT_FLAGS, SensorPolicy, read_scans
from qpshare.errors import InputError

__all__ = [
    "Agent",
    "Decision",
    "Mode",
    "SolverInfo",
    "Tick",
    "build_tick",
    "fault_decision",
    "stick_to_velocity",
]


class Mode(StrEnum):
    """Which rule of the coordinator shaped the command last (Fig. 8 colours by it)."""

    IDLE = "idle"
    AUTONOMOUS = "autonomous"
    MANUAL = "manual"
    GOAL_PROJECTED = "goal_projected"
    GOAL_DROPPED = "goal_dropped"
    OBSTACLE_PROJECTED = "obstacle_projected"
    STOPPED = "stopped"
    BEHAVIOUR = "behaviour"
    FAULT = "fault"
    """Stopped because an input failed (a stale or dead sensor, a lost pose): the reason is in
    the decision's ``flags``."""


def _vec(value: ArrayLike | None, name: str) -> NDArray[np.float64] | None:
    if value is None:
        return None
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (2,):
        return value
    try:
        out = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: expected a 2-vector of numbers ({exc})") from None
    if out.shape != (2,):
        raise InputError(f"{name}: expected a 2-vector, got shape {np.shape(value)}")
    return out


def _real(value: object, name: str) -> float:
    if type(value) is float:
        return value
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise InputError(f"{name}: expected a number, got {value!r}")
    return float(value)


def _points(value: ArrayLike, name: str) -> NDArray[np.float64]:
    """An array (k, 2) of points, or InputError naming the argument."""
    if (
        type(value) is np.ndarray
        and value.dtype == np.float64
        and value.ndim == 2
        and value.shape[1] == 2
    ):
        return value
    try:
        out = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: expected an array of points (k, 2) ({exc})") from None
    if out.size == 0:
        return np.zeros((0, 2))
    if out.ndim != 2 or out.shape[1] != 2:
        raise InputError(f"{name}: expected an array of points (k, 2), got shape {out.shape}")
    return out


@dataclass(frozen=True)
class Agent:
    """Another agent the chair tracks: a companion walking with it, or another chair.

    For a chair, ``position`` and ``velocity`` are those of its controlled point.

    Attributes:
        name: The name behaviours refer to it by.
        position: Position (2,) [m].
        velocity: Velocity (2,) [m/s].
        heading: Heading [rad] (0 for an agent without one).
        omega: Turn rate [rad/s].
    """

    name: str
    position: NDArray[np.float64]
    velocity: NDArray[np.float64] = field(default_factory=lambda: np.zeros(2))
    heading: float = 0.0
    omega: float = 0.0

    def __post_init__(self) -> None:
        for attr in ("position", "velocity"):
            v = _vec(getattr(self, attr), f"Agent.{attr}")
            object.__setattr__(self, attr, v)

    @property
    def finite(self) -> bool:
        """Whether every part of the state is a finite number."""
        return bool(
            np.all(np.isfinite(self.position))
            and np.all(np.isfinite(self.velocity))
            and math.isfinite(self.heading)
            and math.isfinite(self.omega)
        )


@dataclass(frozen=True)
class Tick:
    """The inputs of one control tick, in the world frame.

    Attributes:
        q: Controlled point (2,) [m].
        theta: Heading [rad].
        u_h: The user's velocity for q (2,) [m/s], or None when the stick is at rest.
        grad_phi: ∇φ scaled so that ``-grad_phi`` is the planner's desired velocity (Eq. 4)
            [m/s], or None without a goal.
        obstacles: World points (k, 2) of sensed returns [m].
        nu_prev: (v, ω) of the previous tick, for acceleration limits.
        dt: Tick length [s].
        time: Time of the tick [s].
        flags: Input problems the tick builder handled (see the module table).
        agents: Tracked agents (companions, other chairs) for the behaviours.
        unknown: Unit normals n (k, 2) of sectors the sensors cannot see now: the chair must not
            move toward them (rows ``n·u <= 0``, see :mod:`~qpshare.control.sensing`).
    """

    q: NDArray[np.float64]
    theta: float
    u_h: NDArray[np.float64] | None = None
    grad_phi: NDArray[np.float64] | None = None
    obstacles: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)))
    nu_prev: NDArray[np.float64] = field(default_factory=lambda: np.zeros(2))
    dt: float = 0.05
    time: float = 0.0
    flags: tuple[str, ...] = ()
    agents: tuple[Agent, ...] = ()
    unknown: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)))

    def __post_init__(self) -> None:
        q = _vec(self.q, "q")
        assert q is not None
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "u_h", _vec(self.u_h, "u_h"))
        object.__setattr__(self, "grad_phi", _vec(self.grad_phi, "grad_phi"))
        object.__setattr__(self, "obstacles", _points(self.obstacles, "obstacles"))
        object.__setattr__(self, "unknown", _points(self.unknown, "unknown"))
        nu = _vec(self.nu_prev, "nu_prev")
        object.__setattr__(self, "nu_prev", np.zeros(2) if nu is None else nu)
        if not (math.isfinite(q[0]) and math.isfinite(q[1]) and math.isfinite(self.theta)):
            raise InputError("Tick: q and theta must be finite (build_tick flags a failed pose)")

    @property
    def faults(self) -> tuple[str, ...]:
        """The flags that stop the chair (:data:`~qpshare.control.sensing.FAULT_FLAGS`)."""
        if not self.flags:
            return ()
        return tuple(f for f in self.flags if f in FAULT_FLAGS)

    def agent(self, name: str) -> Agent | None:
        """The tracked agent of that name, or None when it is not known this tick."""
        for a in self.agents:
            if a.name == name:
                return a
        return None

    @property
    def u_phi(self) -> NDArray[np.float64] | None:
        """The planner's desired velocity ``-grad_phi`` [m/s], or None."""
        return None if self.grad_phi is None else -self.grad_phi


@dataclass(frozen=True)
class SolverInfo:
    """How a coordinator found its command.

    Attributes:
        backend: Name of the backend that produced the answer ("heuristic" for Fig. 6).
        status: "optimal" (certified: finite, within every hard row, and the optimum),
            "heuristic" (Fig. 6, which claims no optimum), "fault", "stop rule", "infeasible",
            or what went wrong.
        time: Wall-clock time spent solving [s].
        fallback: The fallback used ("", "exact" or "stop").
        relaxed: Rows dropped to regain feasibility (e.g. "acceleration").
    """

    backend: str
    status: str = "optimal"
    time: float = 0.0
    fallback: str = ""
    relaxed: tuple[str, ...] = ()


@dataclass(frozen=True)
class Decision:
    """A coordinator's answer for one tick.

    Attributes:
        u: Velocity of q (2,) [m/s].
        nu: (v [m/s], ω [rad/s]) = J(θ)⁻¹ u.
        mode: The last rule that changed the command.
        active: Labels of the rows active at the answer (e.g. "goal", "obstacle", "speed").
        n_rows: Number of rows the problem had.
        solver: How the answer was found.
        flags: Input problems handled by the tick builder.
        slack: Per behaviour that gave way this tick, the largest slack of its rows: how far
            its rows are violated to keep the hard rows [units of the row's bound].
    """

    u: NDArray[np.float64]
    nu: NDArray[np.float64]
    mode: Mode
    active: tuple[str, ...] = ()
    n_rows: int = 0
    solver: SolverInfo = field(default_factory=lambda: SolverInfo("none"))
    flags: tuple[str, ...] = ()
    slack: dict[str, float] = field(default_factory=dict)


_NO_POINTS = np.zeros((0, 2))
_NO_POINTS.setflags(write=False)


@njit(cache=True)
def _clean_returns(
    pts: NDArray[np.float64], qx: float, qy: float
) -> tuple[NDArray[np.float64], bool, float]:
    """The finite returns, whether any was dropped, and the distance of the nearest to q."""
    out = np.empty_like(pts)
    k = 0
    nearest = np.inf
    for i in range(pts.shape[0]):
        x, y = pts[i, 0], pts[i, 1]
        if math.isfinite(x) and math.isfinite(y):
            out[k, 0] = x
            out[k, 1] = y
            k += 1
            nearest = min(nearest, math.hypot(x - qx, y - qy))
    return out[:k].copy(), k < pts.shape[0], nearest


def stick_to_velocity(stick: ArrayLike, theta: float, v_max: float) -> NDArray[np.float64]:
    """The velocity of q a stick deflection asks for: ``u_h = v_max R(θ) j``.

    Args:
        stick: (forward, left) in [-1, 1]².
        theta: Heading [rad].
        v_max: Speed at full deflection [m/s].

    Returns:
        u_h (2,) [m/s] in the world frame.
    """
    f, left = np.asarray(stick, dtype=float).reshape(2)
    c, s = math.cos(theta), math.sin(theta)
    return v_max * np.array([c * f - s * left, s * f + c * left])


def fault_decision(tick: Tick, backend: str) -> Decision:
    """The decision of a tick with a fault: stop, :attr:`Mode.FAULT`, the reason in ``flags``.

    Args:
        tick: The tick (``tick.faults`` is not empty).
        backend: Name of the coordinator's backend, for the decision's solver info.

    Returns:
        The stop.
    """
    return Decision(
        np.zeros(2), np.zeros(2), Mode.FAULT, (), 0, SolverInfo(backend, "fault"), tick.flags
    )


_TINY = sys.float_info.min  # smallest normal double: a gradient shorter than this is zero
_ORIGIN = np.zeros(2)
_ORIGIN.setflags(write=False)


def _stick(stick: ArrayLike, name: str) -> tuple[float, float]:
    if isinstance(stick, tuple) and len(stick) == 2:
        f, left = stick
        if type(f) is float and type(left) is float:
            return f, left
    v = _vec(stick, name)
    assert v is not None
    return float(v[0]), float(v[1])


def build_tick(
    *,
    q: ArrayLike,
    theta: float,
    chair: ChairParams,
    stick: ArrayLike | None = None,
    gradient: ArrayLike | None = None,
    goal_speed: float | None = None,
    returns: ArrayLike | None = None,
    scans: Scan | Sequence[Scan] | None = None,
    nu_prev: ArrayLike = (0.0, 0.0),
    dt: float = 0.05,
    time: float = 0.0,
    stick_stamp: float | None = None,
    agents: Sequence[Agent] = (),
    policy: SensorPolicy = DEFAULT_POLICY,
    scan_returns: bool = True,
) -> Tick:
    """Build a clean Tick from raw inputs, handling bad values as the module table says.

    Args:
        q: Controlled point [m].
        theta: Heading [rad].
        chair: The chair (v_max scales the stick; radius for returns inside the disc).
        stick: Joystick (forward, left), or None at rest.
        gradient: ∇φ(q) of the navigation function, or None without a goal.
        goal_speed: Planner speed [m/s]: ``-grad_phi`` has this length; ``chair.v_max`` by
            default (and at most).
        returns: Obstacle points (k, 2) from elsewhere than ``scans`` (a memory, a map) [m].
        scans: This tick's range scans (one or a sequence): their returns, their unknown
            sectors, and whether each is fresh and working (:mod:`~qpshare.control.sensing`).
        nu_prev: (v, ω) of the previous tick (odometry).
        dt: Tick length [s], positive.
        time: Time of the tick [s], on the clock of the stamps.
        stick_stamp: When the stick was read [s]; None when it is read now.
        agents: Tracked agents; those with a non-finite state are dropped.
        policy: Timeouts and thresholds of the sensor checks.
        scan_returns: Whether the scans' returns join ``returns`` (False when ``returns``
            already holds them, e.g. from a memory fed with these scans).

    Returns:
        The tick; ``flags`` lists what was handled, ``faults`` those that stop the chair.

    Raises:
        InputError: An argument has the wrong type or shape, or ``dt``, ``time`` or
            ``goal_speed`` is not a valid number.
    """
    flags: list[str] = []
    if not isinstance(chair, ChairParams):
        raise InputError(f"chair: expected ChairParams, got {type(chair).__name__}")
    dt = _real(dt, "dt")
    if not (math.isfinite(dt) and dt > 0.0):
        raise InputError(f"dt: expected a positive number of seconds, got {dt!r}")
    time = _real(time, "time")
    if not math.isfinite(time):
        raise InputError(f"time: expected a finite number of seconds, got {time!r}")
    q_arr = _vec(q, "q")
    assert q_arr is not None
    theta = _real(theta, "theta")
    qx, qy = float(q_arr[0]), float(q_arr[1])
    if not (math.isfinite(qx) and math.isfinite(qy) and math.isfinite(theta)):
        flags.append("pose_invalid")
        q_arr, qx, qy, theta = _ORIGIN, 0.0, 0.0, 0.0
    nu = _vec(nu_prev, "nu_prev")
    assert nu is not None
    if not (math.isfinite(nu[0]) and math.isfinite(nu[1])):
        flags.append("odometry_invalid")
        nu = _ORIGIN
    u_h = None
    if stick is not None:
        f, left = _stick(stick, "stick")
        if stick_stamp is not None and not (
            abs(time - _real(stick_stamp, "stick_stamp")) <= policy.stick_timeout
        ):
            flags.append("stick_stale")
        if not (math.isfinite(f) and math.isfinite(left)):
            flags.append("stick_invalid")
        else:
            if abs(f) > 1.0 or abs(left) > 1.0:
                flags.append("stick_clipped")
                f, left = min(max(f, -1.0), 1.0), min(max(left, -1.0), 1.0)
            u_h = stick_to_velocity((f, left), theta, chair.v_max)
    speed = chair.v_max
    if goal_speed is not None:
        speed = _real(goal_speed, "goal_speed")
        if not (math.isfinite(speed) and speed >= 0.0):
            raise InputError(f"goal_speed: expected a finite speed >= 0 [m/s], got {goal_speed!r}")
        if speed > chair.v_max:
            flags.append("goal_speed_clipped")
            speed = chair.v_max
        elif speed < 1e-9:  # as 0: a goal row of denormal length has no meaningful scale
            speed = 0.0
    grad = None
    if gradient is not None:
        g = _vec(gradient, "gradient")
        assert g is not None
        gx, gy = float(g[0]), float(g[1])
        m = max(abs(gx), abs(gy))
        if not (math.isfinite(gx) and math.isfinite(gy)):
            flags.append("gradient_invalid")
        elif m < _TINY:
            flags.append("at_goal")
        elif 1e-150 < m < 1e150:
            grad = g * (speed / float(np.hypot(gx, gy)))
        else:  # scale first: the length of a huge or tiny gradient over- or underflows
            gx, gy = gx / m, gy / m
            n = math.hypot(gx, gy)
            grad = np.array([gx * (speed / n), gy * (speed / n)])
    pts = _NO_POINTS if returns is None else _points(returns, "returns")
    unknown = _NO_POINTS
    if scans is not None:
        if isinstance(scans, Scan):
            scans = (scans,)
        elif not (isinstance(scans, Sequence) and all(isinstance(s, Scan) for s in scans)):
            raise InputError("scans: expected a Scan or a sequence of Scans")
        sensed = read_scans(scans, qx, qy, chair.radius, time, policy, scan_returns)
        flags.extend(sensed.flags)
        unknown = sensed.unknown
        if len(sensed.points):
            pts = sensed.points if not len(pts) else np.concatenate([pts, sensed.points])
    pts, dropped, nearest = _clean_returns(np.ascontiguousarray(pts), qx, qy)
    if dropped:
        flags.append("returns_dropped")
    if nearest < chair.radius:
        flags.append("return_inside")
    if isinstance(agents, Agent) or not all(isinstance(a, Agent) for a in agents):
        raise InputError("agents: expected a sequence of Agents")
    known = tuple(a for a in agents if a.finite)
    if len(known) < len(agents):
        flags.append("agents_dropped")
    return Tick(
        q_arr,
        theta,
        u_h,
        grad,
        pts,
        nu,
        dt,
        time,
        tuple(flags),
        known,
        unknown,
    )
