"""One control tick: what it knows and what a coordinator answers.

:class:`Tick` holds the inputs and :class:`Decision` the answer;
:func:`~qpshare.control.builder.build_tick` turns raw inputs into a clean Tick.

The coordinators see a Tick and nothing else, so the same code runs behind the simulator or a
real chair.  The builder is where bad input is caught, each case with one documented reaction
(the table in :mod:`qpshare.control.builder`).
A *value fault* (a sensor or an estimator handing over NaN, infinity or an old reading) gives a
tick with a flag, never an exception; a *fault* flag (:data:`~qpshare.control.sensing.FAULT_FLAGS`)
stops the chair with :attr:`Mode.FAULT`.  A *programming error* (a wrong type or shape, N×3
returns, a negative ``dt``, a non-finite ``goal_speed``) raises
:class:`~qpshare.errors.InputError` naming the argument.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray

from qpshare.control.inputs import points, vec2
from qpshare.control.sensing import FAULT_FLAGS
from qpshare.errors import InputError

__all__ = [
    "STOP_FLAGS",
    "Agent",
    "Decision",
    "Mode",
    "SolverInfo",
    "Tick",
    "fault_decision",
]


STOP_FLAGS = frozenset({"return_inside", "body_closing"})
"""Flags that stop the chair although no input failed: a return inside its disc, a body that
will reach it (a stop, :attr:`Mode.STOPPED`, not a fault)."""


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
    LIMITED = "limited"
    """The user's command was changed by the chair's speed or acceleration limits and nothing
    else (the planner's velocity meeting the limits stays ``autonomous``)."""
    FAULT = "fault"
    """Stopped because an input failed (a stale or dead sensor, a lost pose): the reason is in
    the decision's ``flags``."""
    NO_PATH = "no_path"
    """No path to the goal remains on the map and its mapping layer: the chair stops pulling
    toward the goal; the user can still drive."""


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
            v = vec2(getattr(self, attr), f"Agent.{attr}")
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
        q = vec2(self.q, "q")
        assert q is not None
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "u_h", vec2(self.u_h, "u_h"))
        object.__setattr__(self, "grad_phi", vec2(self.grad_phi, "grad_phi"))
        object.__setattr__(self, "obstacles", points(self.obstacles, "obstacles"))
        object.__setattr__(self, "unknown", points(self.unknown, "unknown"))
        nu = vec2(self.nu_prev, "nu_prev")
        object.__setattr__(self, "nu_prev", np.zeros(2) if nu is None else nu)
        if not (math.isfinite(q[0]) and math.isfinite(q[1]) and math.isfinite(self.theta)):
            raise InputError("Tick: q and theta must be finite (build_tick flags a failed pose)")

    @property
    def stops(self) -> bool:
        """Whether a flag stops the chair although nothing failed (:data:`STOP_FLAGS`)."""
        return any(f in STOP_FLAGS for f in self.flags)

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


_new = object.__new__


def trusted_tick(
    q: NDArray[np.float64],
    theta: float,
    u_h: NDArray[np.float64] | None,
    grad_phi: NDArray[np.float64] | None,
    obstacles: NDArray[np.float64],
    nu_prev: NDArray[np.float64],
    dt: float,
    time: float,
    flags: tuple[str, ...],
    agents: tuple[Agent, ...],
    unknown: NDArray[np.float64],
) -> Tick:
    """A Tick from values already checked, without checking them again (the tick builder's).

    Every argument must be what :class:`Tick` would make of it: float64 arrays of the right
    shapes, finite q and θ.  Anything else goes through ``Tick(...)``, which checks.
    """
    tick: Tick = _new(Tick)
    tick.__dict__.update(
        q=q,
        theta=theta,
        u_h=u_h,
        grad_phi=grad_phi,
        obstacles=obstacles,
        nu_prev=nu_prev,
        dt=dt,
        time=time,
        flags=flags,
        agents=agents,
        unknown=unknown,
    )
    return tick


def trusted_decision(
    u: NDArray[np.float64],
    nu: NDArray[np.float64],
    mode: Mode,
    active: tuple[str, ...],
    n_rows: int,
    backend: str,
    status: str,
    time: float,
    fallback: str,
    relaxed: tuple[str, ...],
    flags: tuple[str, ...],
    slack: dict[str, float],
) -> Decision:
    """A Decision and its SolverInfo from a coordinator's own values, as the dataclasses make them.

    The dataclasses' ``__init__`` (which only assigns, frozen) is skipped: a coordinator makes
    one every tick.
    """
    info: SolverInfo = _new(SolverInfo)
    info.__dict__.update(
        backend=backend, status=status, time=time, fallback=fallback, relaxed=relaxed
    )
    decision: Decision = _new(Decision)
    decision.__dict__.update(
        u=u,
        nu=nu,
        mode=mode,
        active=active,
        n_rows=n_rows,
        solver=info,
        flags=flags,
        slack=slack,
    )
    return decision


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
