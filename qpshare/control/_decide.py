"""Compiled core of the QP coordinator's decision: solve, certify, classify, in one call.

:func:`solve_rows` takes a tick's rows (:mod:`qpshare.control._rows`), leaves out the kinds
named in a bit mask (the rows the coordinator relaxes), solves the rest with the exact solver of
:mod:`qpshare.control._qp2`, certifies the answer by the KKT conditions
(:mod:`qpshare.control.certificate`) and, when it is optimal, classifies it (:func:`classify`:
the rows binding at it, the mode, the worst hard row, ν).  The coordinator calls it once per
problem it solves; with another backend it solves in Python behind the guard and calls
:func:`classify` alone.

ν = J(θ)⁻¹ u is computed as numpy's ``J_inv(θ, d) @ u`` computes it, with one fused
multiply-add per component (OpenBLAS's kernel), so decisions are bit for bit those of the numpy
expression.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, cast

import numpy as np
from llvmlite import ir  # type: ignore[import-untyped]
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic
from numpy.typing import NDArray

from qpshare.control import _qp2
from qpshare.control._rows import (
    ACCELERATION,
    AUTONOMOUS,
    GOAL,
    GOAL_DROPPED,
    IDLE,
    MANUAL,
    OBSTACLE,
    SPEED,
    UNKNOWN,
)
from qpshare.control.certificate import (
    ANSWER_TOLERANCE,
    KKT_TOLERANCE,
    _kkt_residual,
    _worst_violation,
)

__all__ = [
    "MODES",
    "NOT_FINITE",
    "NOT_OPTIMAL",
    "OPTIMAL",
    "UNCERTIFIED",
    "VIOLATES",
    "classify",
    "fma",
    "solve_rows",
]

OPTIMAL, INFEASIBLE, NUMERICAL, UNCERTIFIED = _qp2.OPTIMAL, _qp2.INFEASIBLE, _qp2.NUMERICAL, 3
"""Status of an attempt: the exact solver's three, and an optimum that failed its certificate."""
NOT_FINITE, VIOLATES, NOT_OPTIMAL = 1, 2, 3
"""Why a certificate failed (with the offending value)."""
OBSTACLE_PROJECTED, GOAL_PROJECTED, BEHAVIOUR, LIMITED, STOPPED = 4, 5, 6, 7, 8
MODES = (
    "idle",
    "autonomous",
    "manual",
    "goal_dropped",
    "obstacle_projected",
    "goal_projected",
    "behaviour",
    "limited",
    "stopped",
)
"""Mode of each code (values of :class:`~qpshare.control.tick.Mode`)."""
assert (IDLE, AUTONOMOUS, MANUAL, GOAL_DROPPED) == (0, 1, 2, 3)


@intrinsic
def _fma(typingctx: object, a: object, b: object, c: object) -> tuple[object, object]:
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context: object, builder: Any, signature: object, args: list[Any]) -> Any:
        d = ir.DoubleType()
        fn = cgutils.get_or_insert_function(  # type: ignore[no-untyped-call]
            builder.module, ir.FunctionType(d, [d, d, d]), "llvm.fma.f64"
        )
        return builder.call(fn, args)

    return sig, codegen


fma = cast(Callable[[float, float, float], float], _fma)
"""``a * b + c`` rounded once (LLVM's ``llvm.fma.f64``), inside compiled code only."""


@njit(cache=True)
def classify(
    G: NDArray[np.float64],
    h: NDArray[np.float64],
    kind: NDArray[np.int64],
    weight: NDArray[np.float64],
    drop: int,
    ux: float,
    uy: float,
    rx: float,
    ry: float,
    base: int,
    theta: float,
    d: float,
    slack: NDArray[np.float64],
) -> tuple[int, int, float, float, float]:
    """What an answer u of the kept rows means.

    Args:
        G: Rows (m, 2).
        h: Bounds (m,).
        kind: Kind of each row (m,).
        weight: Slack weight per row (m,), ``inf`` for hard rows; empty when all are hard.
        drop: Bit mask of the kinds left out.
        ux: Answer x [m/s].
        uy: Answer y [m/s].
        rx: Reference x [m/s].
        ry: Reference y [m/s].
        base: Mode before any row acts.
        theta: Heading [rad].
        d: q ahead of the axle [m].
        slack: Out: per kind, the largest violation of its soft rows (left as is where none).

    Returns:
        (active kinds as bits, mode, worst violation of a hard row (inf for NaN, see
        :func:`~qpshare.control.certificate.worst_hard_violation`), v, ω).
    """
    active = 0
    soft_binding = False
    worst = 0.0
    all_hard = weight.shape[0] == 0
    for i in range(h.shape[0]):
        kd = kind[i]
        if (drop >> kd) & 1:
            continue
        res = fma(G[i, 0], ux, G[i, 1] * uy) - h[i]
        scale = 1e-9 * (1.0 + abs(h[i]))
        soft = not all_hard and weight[i] < np.inf
        if res > -scale:
            active |= 1 << kd
            soft_binding = soft_binding or soft
        if soft:
            if res > scale and res > slack[kd]:
                slack[kd] = res
        else:
            v = res / (1.0 + abs(h[i]))
            if not v <= worst:
                worst = v if not math.isnan(v) else np.inf
    changed = math.hypot(ux - rx, uy - ry) > 1e-9
    mode = base
    if changed and ((active >> OBSTACLE) & 1 or (active >> UNKNOWN) & 1):
        mode = OBSTACLE_PROJECTED
    elif changed and (active >> GOAL) & 1:
        mode = GOAL_PROJECTED
    elif changed and soft_binding:
        mode = BEHAVIOUR
    elif changed and base == MANUAL and ((active >> SPEED) & 1 or (active >> ACCELERATION) & 1):
        mode = LIMITED
    if ux == 0.0 and uy == 0.0 and (rx != 0.0 or ry != 0.0):
        mode = STOPPED
    c = math.cos(theta)
    s = math.sin(theta)
    return active, mode, worst, fma(c, ux, s * uy), fma(-s / d, ux, (c / d) * uy)


@njit(cache=True)
def solve_rows(
    G: NDArray[np.float64],
    h: NDArray[np.float64],
    kind: NDArray[np.int64],
    drop: int,
    rx: float,
    ry: float,
    base: int,
    theta: float,
    d: float,
) -> tuple[float, float, int, bool, int, float, int, int, int, float, float, float]:
    """Solve the hard rows not left out by ``drop``, certify, and classify an optimum.

    An empty problem, or one whose reference already satisfies every row exactly, is *trivial*:
    its answer is the reference.  Otherwise the exact solver answers and an optimum is
    certified (finite, within every row, KKT); one that fails is ``UNCERTIFIED`` with answer 0.

    Args:
        G: Rows (m, 2).
        h: Bounds (m,).
        kind: Kind of each row (m,).
        drop: Bit mask of the kinds left out.
        rx: Reference x [m/s].
        ry: Reference y [m/s].
        base: Mode before any row acts.
        theta: Heading [rad].
        d: q ahead of the axle [m].

    Returns:
        (u_x, u_y, status, trivial, why the certificate failed, its value, the kinds present as
        bits, active bits, mode, worst hard violation, v, ω); the last five only for an optimum.
    """
    m = 0
    present = 0
    for i in range(h.shape[0]):
        present |= 1 << kind[i]
        if not (drop >> kind[i]) & 1:
            m += 1
    if m == h.shape[0]:
        Gk, hk = G, h
    else:
        Gk = np.empty((m, 2))
        hk = np.empty(m)
        k = 0
        for i in range(h.shape[0]):
            if not (drop >> kind[i]) & 1:
                Gk[k, 0], Gk[k, 1], hk[k] = G[i, 0], G[i, 1], h[i]
                k += 1
    trivial = m == 0
    if not trivial and math.isfinite(rx) and math.isfinite(ry):
        trivial = _worst_violation(Gk, hk, rx, ry) <= 0.0
    why, value = 0, 0.0
    if trivial:
        ux, uy, status = rx, ry, OPTIMAL
    else:
        r = np.empty(2)
        r[0], r[1] = rx, ry
        u, status, _, _ = _qp2.solve(Gk, hk, r)
        ux, uy = u[0], u[1]
        if status == OPTIMAL:
            if not (math.isfinite(ux) and math.isfinite(uy)):
                why = NOT_FINITE
            else:
                worst = _worst_violation(Gk, hk, ux, uy)
                if not worst <= ANSWER_TOLERANCE:
                    why, value = VIOLATES, worst
                else:
                    kkt = _kkt_residual(Gk, hk, rx, ry, ux, uy, ANSWER_TOLERANCE)
                    if not kkt <= KKT_TOLERANCE * (1.0 + math.hypot(rx, ry)):
                        why, value = NOT_OPTIMAL, kkt
            if why:
                ux, uy, status = 0.0, 0.0, UNCERTIFIED
    if status != OPTIMAL:
        return ux, uy, status, trivial, why, value, present, 0, base, 0.0, 0.0, 0.0
    active, mode, worst, v, w = classify(
        G, h, kind, np.empty(0), drop, ux, uy, rx, ry, base, theta, d, np.empty(0)
    )
    return ux, uy, status, trivial, why, value, present, active, mode, worst, v, w
