"""The tick builder: raw inputs of sensors, estimators and the user become a clean Tick.

Bad input is caught here, each case with one documented reaction.  A *value fault* (a sensor or
an estimator handing over NaN, infinity or an old reading) gives a tick with a flag, never an
exception; a *fault* flag (:data:`~qpshare.control.sensing.FAULT_FLAGS`) stops the chair with
:attr:`~qpshare.control.tick.Mode.FAULT`.  A *programming error* (a wrong type or shape, N×3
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
the user's (v, ω) or u NaN or infinite         no user input this tick (``user_invalid``)
gradient NaN or infinite                       no goal this tick (``gradient_invalid``)
gradient of zero or denormal length            no goal this tick (``at_goal``)
goal_speed above the chair's v_max             v_max (``goal_speed_clipped``)
a return NaN or infinite                       that return is dropped (``returns_dropped``)
a return inside the chair's disc               the chair stops (``return_inside``)
a tracked body reaching the disc (finite       the chair stops (``body_closing``): it is at rest
``contact_time``, or NaN)                      when the body arrives
a tracked agent's state NaN or infinite        that agent is unknown this tick
                                               (``agents_dropped``): its behaviours do not apply
=============================================  ==============================================
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from qpshare.control.chair import ChairParams, J
from qpshare.control.inputs import points, real, vec2
from qpshare.control.scan import Scan
from qpshare.control.sensing import DEFAULT_POLICY, SensorPolicy, read_scans
from qpshare.control.tick import Agent, Tick, trusted_tick
from qpshare.errors import InputError

__all__ = ["build_tick", "stick_to_velocity"]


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


@njit(cache=True)
def _hypot(x: float, y: float) -> float:
    """C's hypot, as numpy's ``np.hypot`` computes it (Python's ``math.hypot`` rounds apart)."""
    return math.hypot(x, y)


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


_TINY = sys.float_info.min  # smallest normal double: a gradient shorter than this is zero
_ORIGIN = np.zeros(2)
_ORIGIN.setflags(write=False)


def _stick(stick: ArrayLike, name: str) -> tuple[float, float]:
    if isinstance(stick, tuple) and len(stick) == 2:
        f, left = stick
        if type(f) is float and type(left) is float:
            return f, left
    v = vec2(stick, name)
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
    user_nu: tuple[float, float] | None = None,
    user_u: ArrayLike | None = None,
    policy: SensorPolicy = DEFAULT_POLICY,
    scan_returns: bool = True,
    contact_time: float = math.inf,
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
        user_nu: The user's command as (v [m/s], ω [rad/s]) instead of a stick (a recorded
            ``cmd_vel``): u_h = J(θ) ν, not clipped to a stick or to the chair's limits (a
            coordinator with limit rows applies those).
        user_u: The user's command as a velocity of q (2,) [m/s] instead of a stick.
        policy: Timeouts and thresholds of the sensor checks.
        scan_returns: Whether the scans' returns join ``returns`` (False when ``returns``
            already holds them, e.g. from a memory fed with these scans).
        contact_time: How soon a moving body reaches the chair's disc if the chair stays
            where it is [s] (:attr:`~qpshare.control.tracking.MotionTracker.contact_time`);
            finite or NaN stops the chair (``body_closing``), inf: no body on its way.

    Returns:
        The tick; ``flags`` lists what was handled, ``faults`` those that stop the chair.

    Raises:
        InputError: An argument has the wrong type or shape, ``dt``, ``time`` or
            ``goal_speed`` is not a valid number, or more than one of ``stick``, ``user_nu``
            and ``user_u`` is given.
    """
    flags: list[str] = []
    if not isinstance(chair, ChairParams):
        raise InputError(f"chair: expected ChairParams, got {type(chair).__name__}")
    dt = real(dt, "dt")
    if not (math.isfinite(dt) and dt > 0.0):
        raise InputError(f"dt: expected a positive number of seconds, got {dt!r}")
    time = real(time, "time")
    if not math.isfinite(time):
        raise InputError(f"time: expected a finite number of seconds, got {time!r}")
    q_arr = vec2(q, "q")
    assert q_arr is not None
    theta = real(theta, "theta")
    qx, qy = float(q_arr[0]), float(q_arr[1])
    if not (math.isfinite(qx) and math.isfinite(qy) and math.isfinite(theta)):
        flags.append("pose_invalid")
        q_arr, qx, qy, theta = _ORIGIN, 0.0, 0.0, 0.0
    nu = vec2(nu_prev, "nu_prev")
    assert nu is not None
    if not (math.isfinite(nu[0]) and math.isfinite(nu[1])):
        flags.append("odometry_invalid")
        nu = _ORIGIN
    u_h = None
    if stick is not None:
        f, left = _stick(stick, "stick")
        if stick_stamp is not None and not (
            abs(time - real(stick_stamp, "stick_stamp")) <= policy.stick_timeout
        ):
            flags.append("stick_stale")
        if not (math.isfinite(f) and math.isfinite(left)):
            flags.append("stick_invalid")
        else:
            if abs(f) > 1.0 or abs(left) > 1.0:
                flags.append("stick_clipped")
                f, left = min(max(f, -1.0), 1.0), min(max(left, -1.0), 1.0)
            c, s = math.cos(theta), math.sin(theta)
            v_max = chair.v_max  # stick_to_velocity, without converting (f, left) again
            u_h = np.array([v_max * (c * f - s * left), v_max * (s * f + c * left)])
    if user_nu is not None or user_u is not None:
        if (stick is not None) + (user_nu is not None) + (user_u is not None) > 1:
            raise InputError("build_tick: give one of stick, user_nu and user_u")
        w = vec2(user_nu if user_nu is not None else user_u, "user_nu" if user_nu else "user_u")
        assert w is not None
        if not np.all(np.isfinite(w)):
            flags.append("user_invalid")
        else:
            u_h = J(float(theta), chair.d) @ w if user_nu is not None else w
    speed = chair.v_max
    if goal_speed is not None:
        speed = real(goal_speed, "goal_speed")
        if not (math.isfinite(speed) and speed >= 0.0):
            raise InputError(f"goal_speed: expected a finite speed >= 0 [m/s], got {goal_speed!r}")
        if speed > chair.v_max:
            flags.append("goal_speed_clipped")
            speed = chair.v_max
        elif speed < 1e-9:  # as 0: a goal row of denormal length has no meaningful scale
            speed = 0.0
    grad = None
    if gradient is not None:
        g = vec2(gradient, "gradient")
        assert g is not None
        gx, gy = float(g[0]), float(g[1])
        m = max(abs(gx), abs(gy))
        if not (math.isfinite(gx) and math.isfinite(gy)):
            flags.append("gradient_invalid")
        elif m < _TINY:
            flags.append("at_goal")
        elif 1e-150 < m < 1e150:
            k = speed / _hypot(gx, gy)
            grad = np.array([gx * k, gy * k])
        else:  # scale first: the length of a huge or tiny gradient over- or underflows
            gx, gy = gx / m, gy / m
            n = math.hypot(gx, gy)
            grad = np.array([gx * (speed / n), gy * (speed / n)])
    pts = _NO_POINTS if returns is None else points(returns, "returns")
    unknown = _NO_POINTS
    if scans is not None:
        if isinstance(scans, Scan):
            scans = (scans,)
        elif not (type(scans) is tuple and all(type(s) is Scan for s in scans)) and not (
            isinstance(scans, Sequence) and all(isinstance(s, Scan) for s in scans)
        ):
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
    if real(contact_time, "contact_time") != math.inf:
        flags.append("body_closing")
    known: tuple[Agent, ...] = ()
    if not (type(agents) is tuple and not agents):
        if isinstance(agents, Agent) or not all(isinstance(a, Agent) for a in agents):
            raise InputError("agents: expected a sequence of Agents")
        known = tuple(a for a in agents if a.finite)
        if len(known) < len(agents):
            flags.append("agents_dropped")
    return trusted_tick(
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
