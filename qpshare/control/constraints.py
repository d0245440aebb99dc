"""Behaviours as linear constraints on the velocity u of q: rows ``G u <= h``.

Every behaviour is a small object with a ``name`` and a method ``rows(tick)`` that returns its
:class:`HalfSpaces` for the tick, or None when it does not apply.  The QP coordinator stacks the
rows of all of them; adding a behaviour is writing one such class (see the README, "Adding a
behaviour").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qpshare.control._rows import active_returns, band_rows, obstacle_rows
from qpshare.control.chair import ChairParams
from qpshare.control.tick import Tick

__all__ = [
    "DEFAULT_C_MIN",
    "DEFAULT_SLACK_WEIGHT",
    "AccelerationLimits",
    "Constraint",
    "GoalConstraint",
    "HalfSpaces",
    "ObstacleConstraint",
    "SpeedLimits",
    "angle_between",
    "barrier_rows",
    "nu_band",
]

DEFAULT_SLACK_WEIGHT = 1000.0
DEFAULT_C_MIN = 0.05
"""Clearance the barrier rows keep [m]: a 0.7 m chair has 0.1 m a side in a 0.9 m door, and a
barrier that keeps all of it makes the door look too narrow under 1 cm of range noise."""


def angle_between(a: ArrayLike, b: ArrayLike) -> float:
    """Angle between two vectors [rad], from 0 to π; 0 when either is zero."""
    if type(a) is np.ndarray and a.shape == (2,) and type(b) is np.ndarray and b.shape == (2,):
        ax, ay, bx, by = float(a[0]), float(a[1]), float(b[0]), float(b[1])
    else:
        ax, ay = np.asarray(a, dtype=float).reshape(2)
        bx, by = np.asarray(b, dtype=float).reshape(2)
    return math.atan2(abs(ax * by - ay * bx), ax * bx + ay * by)


_HARD_WEIGHTS: dict[int, NDArray[np.float64]] = {}


def _hard_weights(n: int) -> NDArray[np.float64]:
    """A read-only array of n infinite weights, shared between row sets of the same size."""
    w = _HARD_WEIGHTS.get(n)
    if w is None:
        w = np.full(n, np.inf)
        w.setflags(write=False)
        if n <= 1024:
            _HARD_WEIGHTS[n] = w
    return w


@dataclass(frozen=True)
class HalfSpaces:
    """Rows ``G u <= h`` with a label per row naming the behaviour it comes from.

    Attributes:
        G: Array (m, 2).
        h: Array (m,).
        labels: One label per row.
        weight: Per row, the weight of its slack: ``inf`` (the default) for a hard row (goal,
            obstacle, limits), a finite weight for a behaviour's row, which gives way to the
            hard rows when they conflict (see :class:`~qpshare.control.coordinators.QPCoordinator`).
    """

    G: NDArray[np.float64]
    h: NDArray[np.float64]
    labels: tuple[str, ...]
    weight: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        G, h, weight = self.G, self.h, self.weight
        # the per-tick path hands over float64 arrays and needs no conversion
        if not (type(G) is np.ndarray and G.dtype == np.float64 and G.ndim == 2):
            object.__setattr__(self, "G", G := np.asarray(G, dtype=float).reshape(-1, 2))
        if not (type(h) is np.ndarray and h.dtype == np.float64 and h.ndim == 1):
            object.__setattr__(self, "h", h := np.asarray(h, dtype=float).reshape(-1))
        if G.shape[0] != h.shape[0] or len(self.labels) != h.shape[0]:
            raise ValueError(
                f"HalfSpaces: {G.shape[0]} rows of G, {h.shape[0]} of h, {len(self.labels)} labels"
            )
        n = h.shape[0]
        if type(weight) is np.ndarray and weight.shape[0] == 0 and weight.ndim == 1:
            weight, ok = _hard_weights(n), True
        elif type(weight) is np.ndarray and weight.dtype == np.float64 and weight.shape == h.shape:
            ok = n == 0 or weight.min() > 0.0  # NaN fails too
        else:
            weight = np.asarray(weight, dtype=float).reshape(-1)
            if weight.shape[0] == 1:
                weight = np.full(n, float(weight[0]))
            ok = weight.shape == h.shape and (n == 0 or weight.min() > 0.0)
        if not ok:
            raise ValueError("HalfSpaces.weight: one positive weight per row, or one for all")
        object.__setattr__(self, "weight", weight)

    @cached_property
    def soft(self) -> NDArray[np.bool_]:
        """Per row, whether it has a finite slack weight (a behaviour's row)."""
        out: NDArray[np.bool_] = np.isfinite(self.weight)
        return out

    @classmethod
    def empty(cls) -> HalfSpaces:
        """No rows."""
        return cls(np.zeros((0, 2)), np.zeros(0), ())

    @classmethod
    def stack(cls, parts: list[HalfSpaces]) -> HalfSpaces:
        """All rows of several sets, in order."""
        if not parts:
            return cls.empty()
        if len(parts) == 1:
            return parts[0]
        labels: tuple[str, ...] = ()
        for p in parts:
            labels += p.labels
        return cls(
            np.concatenate([p.G for p in parts]),
            np.concatenate([p.h for p in parts]),
            labels,
            np.concatenate([p.weight for p in parts]),
        )

    def __len__(self) -> int:
        return int(self.h.shape[0])

    def residual(self, u: ArrayLike) -> NDArray[np.float64]:
        """``G u - h`` per row: positive where u violates the row."""
        out: NDArray[np.float64] = self.G @ np.asarray(u, dtype=float).reshape(2) - self.h
        return out

    def select(self, keep: NDArray[np.bool_]) -> HalfSpaces:
        """The rows where ``keep`` is True."""
        return HalfSpaces(
            self.G[keep], self.h[keep], tuple(np.asarray(self.labels)[keep]), self.weight[keep]
        )


@runtime_checkable
class Constraint(Protocol):
    """A behaviour that limits the velocity of q: returns its rows for a tick, or None."""

    @property
    def name(self) -> str:
        """Label of the behaviour's rows."""
        ...

    def rows(self, tick: Tick) -> HalfSpaces | None:
        """Rows ``G u <= h`` for this tick, or None when the behaviour does not apply."""
        ...


@dataclass(frozen=True)
class GoalConstraint:
    """U_φ: ``∇φ·u <= 0`` keeps φ non-increasing, so the goal is not abandoned (Fig. 5).

    The persistence rule: when the user's input is further than ``phi_limit`` from u_φ the goal
    is dropped for this tick and the row is left out.

    Attributes:
        phi_limit: Persistence cone [rad].
        name: Row label.
    """

    phi_limit: float = 2.0 * math.pi / 3.0
    name: str = "goal"

    def dropped(self, tick: Tick) -> bool:
        """Whether the user is persistent enough to drop the goal this tick."""
        if tick.grad_phi is None or tick.u_h is None or not np.any(tick.u_h):
            return False
        return angle_between(tick.u_h, -tick.grad_phi) >= self.phi_limit

    def rows(self, tick: Tick) -> HalfSpaces | None:
        """The goal row, or None without a goal or when dropped."""
        if tick.grad_phi is None or self.dropped(tick):
            return None
        return HalfSpaces(tick.grad_phi.reshape(1, 2), np.zeros(1), (self.name,))


@dataclass(frozen=True)
class ObstacleConstraint:
    """U_g for every active return: ``∇g_i·u <= b_i`` with ∇g_i the unit vector from q to it.

    A return is active when its clearance, its distance from q minus the chair's radius, is below
    ``delta``.  ``b_i = 0`` is the paper's rule (never close on an obstacle); with
    ``barrier_gain`` α > 0, ``b_i = α (clearance_i - c_min)`` is a barrier-function relaxation that
    lets the chair approach until ``c_min`` and pushes it away inside.

    **The whole disc during a turn.**  A row on u holds only at the start of the tick: the chair
    executes ν = J(θ)⁻¹u for the whole tick, along which q's velocity turns with the heading,
    ``q̇(s) = R(ωs) u``.  Tangent to a return and turning toward it at the ω limit, the rim of
    the disc sweeps into it although ``n·u = 0``.  So each return gives two rows, on u turned by
    ±φ with φ = ω_max T (T = ``sweep``, at least the tick):

        ``n·R(±φ) u <= b cos φ``  (b > 0),   ``n·R(±φ) u <= b``  (b <= 0).

    ``ψ ↦ n·R(ψ)u = A cos(ψ − ψ₀)`` is a sinusoid; with 2φ < π its values at ±φ bound it on the
    whole interval when b <= 0, and when its peak A lies inside, the nearer end is within φ of
    it, so A <= b.  Hence ``n·q̇(s) <= b`` for every s in the tick and every |ω| <= ω_max, and
    the distance of the return from q is at least ``D − n·(q(s) − q(0)) >= D − b s``: the
    clearance never drops below ``c − b s`` during the tick (with the barrier and α T <= 1, never
    below ``c_min``; with the paper's rows, never below its start).  ``sweep = 0`` gives the
    single row of the paper, and is the default with the paper's rows (``barrier_gain = 0``),
    so that the QP with them stays the paper's coordinator exactly.

    Attributes:
        chair: The chair (its radius and ω_max).
        delta: Activation distance δ [m].
        barrier_gain: α [1/s]; 0 for the paper's rows.
        c_min: Clearance the barrier keeps [m].
        name: Row label.
        sweep: T, how long the rows protect the disc at any turn rate up to ω_max [s]; :meth:`rows`
            takes the longer of it and the tick.  None: 0.1 s (ticks up to 0.1 s) with the
            barrier, 0 with the paper's rows.
    """

    chair: ChairParams = field(default_factory=ChairParams)
    delta: float = 0.5
    barrier_gain: float = 0.0
    c_min: float = DEFAULT_C_MIN
    name: str = "obstacle"
    sweep: float | None = None

    def __post_init__(self) -> None:
        if self.sweep is not None and not (
            0.0 <= self.sweep * self.chair.omega_max < 0.25 * math.pi
        ):
            raise ValueError(
                f"ObstacleConstraint.sweep: expected 0 <= sweep * omega_max < π/4, got "
                f"sweep={self.sweep}"
            )

    def turn(self, dt: float | None = None) -> float:
        """φ, the largest turn of q's velocity the rows allow for, over ``max(sweep, dt)`` [rad].

        0 with the paper's rows unless ``sweep`` is given.
        """
        sweep = self.sweep
        if sweep is None:
            if self.barrier_gain <= 0.0:
                return 0.0
            sweep = 0.1
        return self.chair.omega_max * max(sweep, 0.0 if dt is None else float(dt))

    def active(self, tick: Tick) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Unit vectors ∇g (k, 2) toward the active returns and their clearances (k,) [m]."""
        q = tick.q
        grad, clearance = active_returns(
            tick.obstacles, float(q[0]), float(q[1]), self.chair.radius, self.delta
        )
        return grad, clearance

    def rows(self, tick: Tick) -> HalfSpaces | None:
        """Two rows per active return (one with ``sweep = 0``), or None when none is active."""
        return self.rows_from(*self.active(tick), dt=tick.dt)

    def rows_from(
        self, grad: NDArray[np.float64], clearance: NDArray[np.float64], dt: float | None = None
    ) -> HalfSpaces | None:
        """The rows of already computed active returns (see :meth:`active`).

        Args:
            grad: Unit vectors from q to the returns (k, 2).
            clearance: Their clearances (k,) [m].
            dt: The tick [s]; the rows protect the disc over ``max(sweep, dt)``.

        Returns:
            The rows, or None when no return is active.
        """
        if len(clearance) == 0:
            return None
        G, h = obstacle_rows(
            np.ascontiguousarray(grad, dtype=float),
            np.ascontiguousarray(clearance, dtype=float),
            float(self.barrier_gain),
            float(self.c_min),
            float(self.turn(dt)),
        )
        return HalfSpaces(G, h, (self.name,) * len(h))


def nu_band(
    theta: float, d: float, lo: NDArray[np.float64], hi: NDArray[np.float64], name: str
) -> HalfSpaces:
    """``lo <= ν <= hi`` for ν = (v, ω) = J(θ)⁻¹ u, as four rows in u.

    Args:
        theta: Heading [rad].
        d: Offset of q ahead of the axle [m].
        lo: Lower bounds (v [m/s], ω [rad/s]).
        hi: Upper bounds (v [m/s], ω [rad/s]).
        name: Row label.

    Returns:
        The rows.
    """
    G, h = band_rows(float(theta), float(d), float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))
    return HalfSpaces(G, h, (name,) * 4)


@dataclass(frozen=True)
class SpeedLimits:
    """|v| <= v_max and |ω| <= ω_max as four rows in u through ν = J(θ)⁻¹ u.

    Attributes:
        chair: The chair.
        name: Row label.
    """

    chair: ChairParams = field(default_factory=ChairParams)
    name: str = "speed"

    def rows(self, tick: Tick) -> HalfSpaces:
        """The four rows."""
        lim = np.array([self.chair.v_max, self.chair.omega_max])
        return nu_band(tick.theta, self.chair.d, -lim, lim, self.name)


@dataclass(frozen=True)
class AccelerationLimits:
    """|v - v_prev| <= a_max dt and |ω - ω_prev| <= α_max dt as four rows in u.

    Attributes:
        chair: The chair.
        name: Row label.
    """

    chair: ChairParams = field(default_factory=ChairParams)
    name: str = "acceleration"

    def rows(self, tick: Tick) -> HalfSpaces:
        """The four rows."""
        step = np.array([self.chair.a_max, self.chair.alpha_max]) * tick.dt
        return nu_band(
            tick.theta, self.chair.d, tick.nu_prev - step, tick.nu_prev + step, self.name
        )


def barrier_rows(
    g: NDArray[np.float64],
    grad: NDArray[np.float64],
    dg_dt: NDArray[np.float64],
    gain: float,
    name: str,
    weight: float = DEFAULT_SLACK_WEIGHT,
) -> HalfSpaces:
    """Rows that keep ``g(q, t) <= 0`` as a barrier: ``ġ <= −α g``.

    With ``ġ = ∇g·u + ∂g/∂t`` this is ``∇g·u <= −α g − ∂g/∂t``: far inside the set the row is
    loose, on its boundary it forbids leaving, and outside it asks for a return at rate α.

    Args:
        g: Values (k,) [m].
        grad: ∇_q g (k, 2) [1].
        dg_dt: ∂g/∂t (k,), the part of ġ that the chair does not control (a moving companion)
            [m/s].
        gain: α [1/s].
        name: Row label.
        weight: Slack weight of every row; ``inf`` for hard rows.

    Returns:
        The rows.
    """
    h = -gain * np.asarray(g, dtype=float).reshape(-1) - np.asarray(dg_dt, dtype=float).reshape(-1)
    return HalfSpaces(grad, h, (name,) * len(h), np.full(len(h), float(weight)))
