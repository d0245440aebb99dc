"""One control tick: what it knows, what a coordinator answers, and the tick builder.

:class:`Tick` holds the inputs, :class:`Decision` the answer, and :func:`build_tick` turns raw
inputs into a clean Tick.

The coordinators see a Tick and nothing else, so the same code runs behind the simulator or a
real chair.  The builder is where bad input is caught, each case with one documented reaction:

=============================================  ==============================================
input                                          reaction
=============================================  ==============================================
joystick NaN or infinite                       no user input this tick (``stick_invalid``)
joystick outside [-1, 1]²                      clipped to the square (``stick_clipped``)
gradient NaN or infinite                       no goal this tick (``gradient_invalid``)
gradient of zero length (at the goal)          no goal this tick (``at_goal``)
a return NaN or infinite                       that return is dropped (``returns_dropped``)
a return inside the chair's disc               the chair stops (``return_inside``)
a tracked agent's state NaN or infinite        that agent is unknown this tick
                                               (``agents_dropped``): its behaviours do not apply
=============================================  ==============================================
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from qpshare.control.chair import ChairParams

__all__ = [
    "Agent",
    "Decision",
    "Mode",
    "SolverInfo",
    "Tick",
    "build_tick",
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
    NO_PATH = "no_path"


def _vec(value: ArrayLike | None, name: str) -> NDArray[np.float64] | None:
    if value is None:
        return None
    out = np.asarray(value, dtype=float).reshape(-1)
    if out.shape != (2,):
        raise ValueError(f"{name}: expected a 2-vector, got shape {np.shape(value)}")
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

    def __post_init__(self) -> None:
        q = _vec(self.q, "q")
        assert q is not None
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "u_h", _vec(self.u_h, "u_h"))
        object.__setattr__(self, "grad_phi", _vec(self.grad_phi, "grad_phi"))
        obs = np.asarray(self.obstacles, dtype=float).reshape(-1, 2)
        object.__setattr__(self, "obstacles", obs)
        nu = _vec(self.nu_prev, "nu_prev")
        object.__setattr__(self, "nu_prev", np.zeros(2) if nu is None else nu)
        if not (np.all(np.isfinite(q)) and math.isfinite(self.theta)):
            raise ValueError("Tick: q and theta must be finite (the pose estimate failed)")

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
        status: "optimal", "infeasible", or what went wrong.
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


def build_tick(
    *,
    q: ArrayLike,
    theta: float,
    chair: ChairParams,
    stick: ArrayLike | None = None,
    gradient: ArrayLike | None = None,
    goal_speed: float | None = None,
    returns: ArrayLike | None = None,
    nu_prev: ArrayLike = (0.0, 0.0),
    dt: float = 0.05,
    time: float = 0.0,
    agents: Sequence[Agent] = (),
) -> Tick:
    """Build a clean Tick from raw inputs, handling bad values as the module table says.

    Args:
        q: Controlled point [m].
        theta: Heading [rad].
        chair: The chair (v_max scales the stick; radius for returns inside the disc).
        stick: Joystick (forward, left), or None at rest.
        gradient: ∇φ(q) of the navigation function, or None without a goal.
        goal_speed: Planner speed [m/s]: ``-grad_phi`` has this length; ``chair.v_max`` by
            default.
        returns: Sensed obstacle points (k, 2) [m].
        nu_prev: (v, ω) of the previous tick.
        dt: Tick length [s].
        time: Time [s].
        agents: Tracked agents; those with a non-finite state are dropped.

    Returns:
        The tick; ``flags`` lists what was handled.
    """
    flags: list[str] = []
    q_arr = np.asarray(q, dtype=float).reshape(2)
    u_h = None
    if stick is not None:
        j = np.asarray(stick, dtype=float).reshape(2)
        if not np.all(np.isfinite(j)):
            flags.append("stick_invalid")
        else:
            if np.any(np.abs(j) > 1.0):
                flags.append("stick_clipped")
                j = np.clip(j, -1.0, 1.0)
            u_h = stick_to_velocity(j, theta, chair.v_max)
    grad = None
    if gradient is not None:
        g = np.asarray(gradient, dtype=float).reshape(2)
        n = float(np.hypot(g[0], g[1]))
        if not np.all(np.isfinite(g)):
            flags.append("gradient_invalid")
        elif n == 0.0:
            flags.append("at_goal")
        else:
            speed = chair.v_max if goal_speed is None else float(goal_speed)
            grad = g * (speed / n)
    pts = np.zeros((0, 2)) if returns is None else np.asarray(returns, dtype=float).reshape(-1, 2)
    pts, dropped, nearest = _clean_returns(
        np.ascontiguousarray(pts), float(q_arr[0]), float(q_arr[1])
    )
    if dropped:
        flags.append("returns_dropped")
    if nearest < chair.radius:
        flags.append("return_inside")
    known = tuple(a for a in agents if a.finite)
    if len(known) < len(agents):
        flags.append("agents_dropped")
    return Tick(
        q_arr,
        float(theta),
        u_h,
        grad,
        pts,
        np.asarray(nu_prev, float),
        dt,
        time,
        tuple(flags),
        known,
    )
