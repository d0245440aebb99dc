"""Certificates of the 2-D projection QP ``min ½‖u − r‖² s.t. G u <= h``: is an answer usable?

:func:`check_answer` tests that an answer is finite and within every row; :func:`certify` also
that it is the optimum, by the KKT conditions, in O(m) and without solving again.  The
coordinators run both on their own copies of the problem, whatever backend answered.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

__all__ = [
    "ANSWER_TOLERANCE",
    "KKT_TOLERANCE",
    "certify",
    "check_answer",
    "worst_hard_violation",
]

ANSWER_TOLERANCE = 1e-7
"""Largest row violation of an answer, relative to ``1 + |h_i|``."""
KKT_TOLERANCE = 1e-6
"""Largest stationarity residual ``‖(r − u) − Gᵀλ‖`` of an optimal answer, relative to
``1 + ‖r‖`` [m/s]: an answer that passes is the optimum of a problem whose reference is that
close to r (the projection is 1-Lipschitz in r)."""


def check_answer(
    u: NDArray[np.float64],
    G: NDArray[np.float64],
    h: NDArray[np.float64],
    tol: float = ANSWER_TOLERANCE,
) -> str:
    """Why an answer cannot be used, or "" when it can.

    Args:
        u: The answer.
        G: Rows (m, 2).
        h: Bounds (m,).
        tol: Largest violation allowed, relative to ``1 + |h_i|``.

    Returns:
        "" when u is finite and satisfies every row within tol, else a reason.
    """
    u = np.asarray(u, dtype=float).reshape(-1)
    if u.shape != (2,) or not (math.isfinite(u[0]) and math.isfinite(u[1])):
        return "non-finite answer"
    if len(h):
        worst = _worst_violation(G, h, float(u[0]), float(u[1]))
        if worst > tol or math.isnan(worst):
            return f"violates a row by {worst:.3g}"
    return ""


@njit(cache=True)
def _worst_violation(G: NDArray[np.float64], h: NDArray[np.float64], x: float, y: float) -> float:
    worst = -np.inf
    for i in range(h.shape[0]):
        v = (G[i, 0] * x + G[i, 1] * y - h[i]) / (1.0 + abs(h[i]))
        if math.isnan(v):
            return math.nan
        worst = max(worst, v)
    return worst


def certify(
    u: NDArray[np.float64],
    G: NDArray[np.float64],
    h: NDArray[np.float64],
    r: NDArray[np.float64],
    tol: float = ANSWER_TOLERANCE,
    kkt_tol: float = KKT_TOLERANCE,
) -> str:
    """Why u is not the optimum of ``min ½‖u − r‖² s.t. G u <= h``, or "" when it is.

    The certificate is the KKT conditions of the 2-D problem, cheaper than solving again: u is
    finite and within every row (:func:`check_answer`), and ``r − u`` is a non-negative
    combination ``Σ λ_i G_i`` of the rows binding at u (within ``tol``) up to a residual of
    ``kkt_tol (1 + ‖r‖)``.  In the plane two binding rows suffice (those nearest in angle to
    ``r − u`` on either side), so the test is O(m).  NaN anywhere fails.

    Args:
        u: The answer (2,).
        G: Rows (m, 2).
        h: Bounds (m,).
        r: The reference (2,).
        tol: Largest row violation, relative to ``1 + |h_i|``; rows this close count as binding.
        kkt_tol: Largest stationarity residual, relative to ``1 + ‖r‖`` [m/s].

    Returns:
        "" for a certified optimum, else the reason.
    """
    u = np.asarray(u, dtype=float).reshape(-1)
    if u.shape != (2,) or not (math.isfinite(u[0]) and math.isfinite(u[1])):
        return "non-finite answer"
    r = np.asarray(r, dtype=float).reshape(-1)
    if r.shape != (2,) or not (math.isfinite(r[0]) and math.isfinite(r[1])):
        return "non-finite reference"
    x, y = float(u[0]), float(u[1])
    G = np.ascontiguousarray(G, dtype=float)
    h = np.ascontiguousarray(h, dtype=float)
    if G.ndim != 2 or G.shape[1:] != (2,) or h.shape != (G.shape[0],):
        return f"malformed rows: G {G.shape}, h {h.shape}"
    if len(h):
        worst = _worst_violation(G, h, x, y)
        if not worst <= tol:
            return f"violates a row by {worst:.3g}"
    residual = _kkt_residual(G, h, float(r[0]), float(r[1]), x, y, tol)
    if not residual <= kkt_tol * (1.0 + math.hypot(r[0], r[1])):
        return f"not optimal (KKT residual {residual:.3g})"
    return ""


@njit(cache=True)
def _kkt_residual(
    G: NDArray[np.float64],
    h: NDArray[np.float64],
    rx: float,
    ry: float,
    x: float,
    y: float,
    tol: float,
) -> float:
    """The least ‖(r − u) − Σ λ_i G_i‖ over λ >= 0 on the rows binding at u."""
    sx = rx - x
    sy = ry - y
    ns = math.hypot(sx, sy)
    if ns == 0.0:
        return 0.0
    # the binding normals nearest in angle to s on either side
    pos = np.inf
    neg = -np.inf
    ip = -1
    ineg = -1
    for i in range(h.shape[0]):
        gx, gy = G[i, 0], G[i, 1]
        if not (gx * x + gy * y - h[i] >= -tol * (1.0 + abs(h[i]))):
            continue
        if abs(gx) + abs(gy) < 1e-30:
            # a row this short is vacuous at the solvers' tolerance (a denormal goal row)
            continue
        phi = math.atan2(sx * gy - sy * gx, sx * gx + sy * gy)
        if phi >= 0.0 and phi < pos:
            pos, ip = phi, i
        if phi <= 0.0 and phi > neg:
            neg, ineg = phi, i
    best = ns  # λ = 0
    for i in (ip, ineg):
        if i < 0:
            continue
        gx, gy = G[i, 0], G[i, 1]
        gg = gx * gx + gy * gy
        if not gg > 0.0:
            continue
        lam = max(0.0, (sx * gx + sy * gy) / gg)
        best = min(best, math.hypot(sx - lam * gx, sy - lam * gy))
    if ip >= 0 and ineg >= 0 and ip != ineg and pos - neg <= math.pi:
        ax, ay, bx, by = G[ip, 0], G[ip, 1], G[ineg, 0], G[ineg, 1]
        det = ax * by - ay * bx
        if det != 0.0:
            a = (sx * by - sy * bx) / det
            b = (ax * sy - ay * sx) / det
            if a >= 0.0 and b >= 0.0:
                best = min(best, math.hypot(sx - a * ax - b * bx, sy - a * ay - b * by))
    return best


@njit(cache=True)
def worst_hard_violation(
    G: NDArray[np.float64], h: NDArray[np.float64], weight: NDArray[np.float64], x: float, y: float
) -> float:
    """The largest violation of a hard row (weight ``inf``) at (x, y), relative to ``1 + |h_i|``.

    0 when none is violated, ``inf`` when a row gives NaN.
    """
    worst = 0.0
    for i in range(h.shape[0]):
        if weight[i] < np.inf:
            continue
        v = (G[i, 0] * x + G[i, 1] * y - h[i]) / (1.0 + abs(h[i]))
        if not v <= worst:  # NaN as well
            worst = v if not math.isnan(v) else np.inf
    return worst
