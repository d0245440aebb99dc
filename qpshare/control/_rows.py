"""Compiled rows of one tick's QP: goal, obstacles (swept or not), unknown space, chair limits.

The constraint objects of :mod:`qpshare.control.constraints` and the QP coordinator both build
their rows here, so there is one construction of each row.  Every kernel takes positional,
contiguous float64 arrays and plain scalars (numba's keyword defaults cost tens of µs a call).
The arithmetic is that of the numpy expressions the rows were first written with, operation for
operation, so seeded runs stay bit for bit.

Rows are tagged with a *kind*, an index into :data:`LABELS`; behaviours' rows take the indices
after it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

__all__ = [
    "ACCELERATION",
    "GOAL",
    "LABELS",
    "OBSTACLE",
    "PARAMS",
    "SPEED",
    "UNKNOWN",
    "active_returns",
    "band_rows",
    "obstacle_rows",
    "tick_rows",
]

GOAL, OBSTACLE, UNKNOWN, SPEED, ACCELERATION = 0, 1, 2, 3, 4
LABELS = ("goal", "obstacle", "unknown", "speed", "acceleration")
"""Label of each built-in kind of row, in stacking order."""

# base modes, as indices of the coordinator's mode table
IDLE, AUTONOMOUS, MANUAL, GOAL_DROPPED = 0, 1, 2, 3


@njit(cache=True)
def active_returns(
    points: NDArray[np.float64], qx: float, qy: float, radius: float, delta: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Unit vectors (k, 2) from q toward the returns with clearance below delta, and those [m]."""
    n = points.shape[0]
    grad = np.empty((n, 2))
    clearance = np.empty(n)
    k = 0
    for i in range(n):
        dx = points[i, 0] - qx
        dy = points[i, 1] - qy
        d = math.hypot(dx, dy)
        c = d - radius
        if c < delta and d > 0.0:
            grad[k, 0] = dx / d
            grad[k, 1] = dy / d
            clearance[k] = c
            k += 1
    return grad[:k].copy(), clearance[:k].copy()


@njit(cache=True)
def _put_obstacles(
    G: NDArray[np.float64],
    h: NDArray[np.float64],
    at: int,
    grad: NDArray[np.float64],
    clearance: NDArray[np.float64],
    gain: float,
    c_min: float,
    phi: float,
) -> int:
    """Write the obstacle rows from row ``at``; the next free row."""
    n = clearance.shape[0]
    if phi == 0.0:
        for i in range(n):
            G[at + i, 0] = grad[i, 0]
            G[at + i, 1] = grad[i, 1]
            h[at + i] = gain * (clearance[i] - c_min) if gain > 0.0 else 0.0
        return at + int(n)
    c = math.cos(phi)
    s = math.sin(phi)
    for i in range(n):
        nx = grad[i, 0]
        ny = grad[i, 1]
        b = gain * (clearance[i] - c_min) if gain > 0.0 else 0.0
        hb = b * c if b > 0.0 else b
        k = at + 2 * i
        # n·R(ψ)u = (R(−ψ) n)·u
        G[k, 0] = c * nx + s * ny
        G[k, 1] = -s * nx + c * ny
        G[k + 1, 0] = c * nx - s * ny
        G[k + 1, 1] = s * nx + c * ny
        h[k] = hb
        h[k + 1] = hb
    return at + 2 * int(n)


@njit(cache=True)
def obstacle_rows(
    grad: NDArray[np.float64],
    clearance: NDArray[np.float64],
    gain: float,
    c_min: float,
    phi: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Rows (G, h) of active returns: ``n·R(±φ)u <= b`` of ObstacleConstraint (one if φ = 0).

    Args:
        grad: Unit vectors from q to the returns (k, 2).
        clearance: Their clearances (k,) [m].
        gain: Barrier gain α [1/s]; 0 for the paper's rows (b = 0).
        c_min: Clearance kept by the barrier [m].
        phi: Turn φ of q's velocity the rows allow for [rad]; 0 for one row per return.

    Returns:
        G (m, 2) and h (m,).
    """
    m = clearance.shape[0] * (1 if phi == 0.0 else 2)
    G = np.empty((m, 2))
    h = np.empty(m)
    _put_obstacles(G, h, 0, grad, clearance, gain, c_min, phi)
    return G, h


@njit(cache=True)
def _put_band(
    G: NDArray[np.float64],
    h: NDArray[np.float64],
    at: int,
    c: float,
    s: float,
    d: float,
    lo0: float,
    lo1: float,
    hi0: float,
    hi1: float,
) -> None:
    """``lo <= J(θ)⁻¹ u <= hi`` as four rows from row ``at`` (see nu_band)."""
    a = -s / d
    b = c / d
    G[at, 0], G[at, 1], h[at] = c, s, hi0
    G[at + 1, 0], G[at + 1, 1], h[at + 1] = a, b, hi1
    G[at + 2, 0], G[at + 2, 1], h[at + 2] = -c, -s, -lo0
    G[at + 3, 0], G[at + 3, 1], h[at + 3] = -a, -b, -lo1


@njit(cache=True)
def band_rows(
    theta: float, d: float, lo0: float, lo1: float, hi0: float, hi1: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``lo <= ν <= hi`` for ν = J(θ)⁻¹ u as four rows (G, h) in u (see nu_band)."""
    G = np.empty((4, 2))
    h = np.empty(4)
    _put_band(G, h, 0, math.cos(theta), math.sin(theta), d, lo0, lo1, hi0, hi1)
    return G, h


@njit(cache=True)
def _angle(ax: float, ay: float, bx: float, by: float) -> float:
    return math.atan2(abs(ax * by - ay * bx), ax * bx + ay * by)


PARAMS = (
    "radius",
    "delta",
    "barrier_gain",
    "c_min",
    "phi_limit",
    "d",
    "v_max",
    "omega_max",
    "a_max",
    "alpha_max",
    "gamma_limit",
)
"""The coordinator's constants, in the order of :func:`tick_rows`'s ``params``."""


@njit(cache=True)
def tick_rows(
    qx: float,
    qy: float,
    theta: float,
    has_goal: bool,
    gx: float,
    gy: float,
    has_user: bool,
    hx: float,
    hy: float,
    obstacles: NDArray[np.float64],
    unknown: NDArray[np.float64],
    nu0: float,
    nu1: float,
    dt: float,
    phi: float,
    limits: bool,
    paper_stop: bool,
    params: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64], float, float, int, bool]:
    """Every hard row of a tick, stacked goal, obstacles, unknown, speed, acceleration.

    Args:
        qx: q x [m].
        qy: q y [m].
        theta: Heading [rad].
        has_goal: Whether there is a goal (gx, gy) = ∇φ scaled [m/s].
        gx: ∇φ x.
        gy: ∇φ y.
        has_user: Whether the user gives (hx, hy) = u_h [m/s].
        hx: u_h x.
        hy: u_h y.
        obstacles: Returns (k, 2) [m].
        unknown: Unit normals (k, 2) of unseen sectors.
        nu0: Previous v [m/s].
        nu1: Previous ω [rad/s].
        dt: Tick [s].
        phi: Turn allowed for by the obstacle rows [rad] (0: one row per return).
        limits: Add speed and acceleration rows.
        paper_stop: Apply the paper's stop rule.
        params: The constants of :data:`PARAMS`: chair radius [m], activation distance δ [m],
            barrier gain α [1/s], barrier clearance [m], persistence cone [rad], q ahead of the
            axle [m], speed and turn rate limits [m/s, rad/s], acceleration limits [m/s²,
            rad/s²], stop cone [rad].

    Returns:
        (G, h, kind, r_x, r_y, base mode, stop): the rows, their kinds, the reference u_ref, the
        mode before any row acts, and whether the paper's stop rule fired.
    """
    radius, delta, gain, c_min, phi_limit = params[0], params[1], params[2], params[3], params[4]
    d, v_max, omega_max, a_max, alpha_max = params[5], params[6], params[7], params[8], params[9]
    gamma_limit = params[10]
    dropped = False
    if has_goal and has_user and (hx != 0.0 or hy != 0.0):
        dropped = _angle(hx, hy, -gx, -gy) >= phi_limit
    if has_user:
        rx, ry = hx, hy
        base = GOAL_DROPPED if dropped else MANUAL
    elif has_goal:
        rx, ry = -gx, -gy
        base = AUTONOMOUS
    else:
        rx, ry = 0.0, 0.0
        base = IDLE
    grad, clearance = active_returns(obstacles, qx, qy, radius, delta)
    n_goal = 1 if has_goal and not dropped else 0
    n_obs = clearance.shape[0] * (1 if phi == 0.0 else 2)
    n_unk = unknown.shape[0]
    m = n_goal + n_obs + n_unk + (8 if limits else 0)
    G = np.empty((m, 2))
    h = np.empty(m)
    kind = np.empty(m, dtype=np.int64)
    k = 0
    if n_goal:
        G[0, 0], G[0, 1], h[0], kind[0] = gx, gy, 0.0, GOAL
        k = 1
    _put_obstacles(G, h, k, grad, clearance, gain, c_min, phi)
    kind[k : k + n_obs] = OBSTACLE
    k += n_obs
    for i in range(n_unk):
        G[k, 0], G[k, 1], h[k], kind[k] = unknown[i, 0], unknown[i, 1], 0.0, UNKNOWN
        k += 1
    if limits:
        c = math.cos(theta)
        s = math.sin(theta)
        _put_band(G, h, k, c, s, d, -v_max, -omega_max, v_max, omega_max)
        kind[k : k + 4] = SPEED
        s0 = a_max * dt
        s1 = alpha_max * dt
        _put_band(G, h, k + 4, c, s, d, nu0 - s0, nu1 - s1, nu0 + s0, nu1 + s1)
        kind[k + 4 : k + 8] = ACCELERATION
    stop = False
    if paper_stop and (rx != 0.0 or ry != 0.0) and clearance.shape[0]:
        j = 0
        for i in range(1, clearance.shape[0]):
            if clearance[i] < clearance[j]:
                j = i
        stop = _angle(rx, ry, -grad[j, 0], -grad[j, 1]) >= gamma_limit
    return G, h, kind, rx, ry, base, stop
