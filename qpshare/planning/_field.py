"""Compiled reading of a navigation function (numba): value, descent direction and descent.

The gradient blends per-cell descent vectors that never point into a wall (see
:mod:`qpshare.planning.navigation`); cell units, C-contiguous arrays, no world frame.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

_DR = np.array([-1, -1, -1, 0, 0, 1, 1, 1], dtype=np.int64)
_DC = np.array([-1, 0, 1, -1, 1, -1, 0, 1], dtype=np.int64)
_SQRT2 = math.sqrt(2.0)


@njit(cache=True)
def _descent(
    phi: NDArray[np.float64], reach: NDArray[np.bool_], r: int, c: int, unit: float
) -> tuple[float, float]:
    # Steepest discrete ascent vector (d/dcol, d/drow) at a cell centre, in value per cell.
    # A reachable cell only looks at reachable neighbours without cutting corners, so the field
    # there follows the plan; any other cell looks at all its neighbours and its vector is
    # scaled to the length `unit`, so the steep penalty off the plan does not swamp the blend.
    rows, cols = phi.shape
    p0 = phi[r, c]
    best = 0.0
    gx = 0.0
    gy = 0.0
    own = reach[r, c]
    inner = own
    for k in range(8):
        rr = r + _DR[k]
        cc = c + _DC[k]
        if rr < 0 or rr >= rows or cc < 0 or cc >= cols:
            inner = False
            continue
        if own:
            if not reach[rr, cc]:
                inner = False
                continue
            if _DR[k] != 0 and _DC[k] != 0 and not (reach[r, cc] and reach[rr, c]):
                continue
        length = _SQRT2 if (_DR[k] != 0 and _DC[k] != 0) else 1.0
        slope = (p0 - phi[rr, cc]) / length
        if slope > best:
            best = slope
            gx = -_DC[k] / length * slope
            gy = -_DR[k] / length * slope
    if not own:
        if best > 0.0:
            norm = math.hypot(gx, gy)
            gx *= unit / norm
            gy *= unit / norm
        return gx, gy
    # Inside the plan, prefer the central difference, which is not limited to eight directions,
    # wherever it is a descent direction within 60 degrees of the steepest discrete one.  On the
    # plan's rim keep the discrete step to a reachable neighbour, which cuts no corner: a
    # central difference there would lead the chair off the plan toward the wall it skirts.
    if not inner:
        return gx, gy
    cx = _difference(phi, reach, r, c, 0, 1)
    cy = _difference(phi, reach, r, c, 1, 0)
    dot = cx * gx + cy * gy
    if dot > 0.5 * math.hypot(cx, cy) * math.hypot(gx, gy):
        return cx, cy
    return gx, gy


@njit(cache=True)
def _difference(
    phi: NDArray[np.float64], reach: NDArray[np.bool_], r: int, c: int, dr: int, dc: int
) -> float:
    # Central difference of phi along one axis over reachable neighbours, one-sided at the edge
    # of the plan, 0 where neither neighbour is on it.
    rows, cols = phi.shape
    r0, c0, r1, c1 = r - dr, c - dc, r + dr, c + dc
    lo = 0 <= r0 < rows and 0 <= c0 < cols and reach[r0, c0]
    hi = 0 <= r1 < rows and 0 <= c1 < cols and reach[r1, c1]
    if lo and hi:
        return float(0.5 * (phi[r1, c1] - phi[r0, c0]))
    if hi:
        return float(phi[r1, c1] - phi[r, c])
    if lo:
        return float(phi[r, c] - phi[r0, c0])
    return 0.0


@njit(cache=True)
def interpolate_field(
    phi: NDArray[np.float64],
    reach: NDArray[np.bool_],
    grid_points: NDArray[np.float64],
    unit: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Bilinear value and descent-field gradient at continuous grid points.

    Where some of the four surrounding cells are reachable, the value blends only those (their
    weights renormalised), so the steep penalty off the plan does not leak onto it.

    Args:
        phi: Finite values at cell centres (rows, cols).
        reach: Cells whose value comes from the plan itself (rows, cols).
        grid_points: Array (n, 2) of (col, row) grid coordinates; cell (r, c) spans
            [c, c+1) x [r, r+1).  Points outside the grid take the border values.
        unit: Length of the field vector of a cell off the plan [value per cell].

    Returns:
        Values (n,) and gradients (n, 2) in value per cell along (col, row).
    """
    rows, cols = phi.shape
    n = grid_points.shape[0]
    val = np.empty(n)
    grad = np.empty((n, 2))
    for i in range(n):
        x = min(max(grid_points[i, 0] - 0.5, 0.0), cols - 1.0)
        y = min(max(grid_points[i, 1] - 0.5, 0.0), rows - 1.0)
        c0 = min(int(x), cols - 2) if cols > 1 else 0
        r0 = min(int(y), rows - 2) if rows > 1 else 0
        c1 = min(c0 + 1, cols - 1)
        r1 = min(r0 + 1, rows - 1)
        tx = x - c0
        ty = y - r0
        w00 = (1 - tx) * (1 - ty)
        w01 = tx * (1 - ty)
        w10 = (1 - tx) * ty
        w11 = tx * ty
        on = w00 * reach[r0, c0] + w01 * reach[r0, c1] + w10 * reach[r1, c0] + w11 * reach[r1, c1]
        if on > 0.0:
            val[i] = (
                w00 * reach[r0, c0] * phi[r0, c0]
                + w01 * reach[r0, c1] * phi[r0, c1]
                + w10 * reach[r1, c0] * phi[r1, c0]
                + w11 * reach[r1, c1] * phi[r1, c1]
            ) / on
        else:
            val[i] = w00 * phi[r0, c0] + w01 * phi[r0, c1] + w10 * phi[r1, c0] + w11 * phi[r1, c1]
        g00x, g00y = _descent(phi, reach, r0, c0, unit)
        g01x, g01y = _descent(phi, reach, r0, c1, unit)
        g10x, g10y = _descent(phi, reach, r1, c0, unit)
        g11x, g11y = _descent(phi, reach, r1, c1, unit)
        grad[i, 0] = w00 * g00x + w01 * g01x + w10 * g10x + w11 * g11x
        grad[i, 1] = w00 * g00y + w01 * g01y + w10 * g10y + w11 * g11y
    return val, grad


@njit(cache=True)
def descend(
    phi: NDArray[np.float64],
    reach: NDArray[np.bool_],
    start: NDArray[np.float64],
    goal_row: int,
    goal_col: int,
    step: float,
    max_steps: int,
    unit: float,
) -> NDArray[np.float64]:
    """Follow the normalised negative field from a grid point until the goal cell.

    Args:
        phi: Values at cell centres (rows, cols).
        reach: Cells whose value comes from the plan (rows, cols).
        start: Grid point (col, row).
        goal_row: Row of the goal cell.
        goal_col: Column of the goal cell.
        step: Step length [cells].
        max_steps: Bound on the number of steps.
        unit: As for :func:`interpolate_field`.

    Returns:
        The visited grid points (k, 2), starting at ``start``.
    """
    out = np.empty((max_steps + 1, 2))
    out[0, 0] = start[0]
    out[0, 1] = start[1]
    pt = np.empty((1, 2))
    k = 0
    while k < max_steps:
        x = out[k, 0]
        y = out[k, 1]
        if math.floor(x) == goal_col and math.floor(y) == goal_row:
            break
        pt[0, 0] = x
        pt[0, 1] = y
        _, g = interpolate_field(phi, reach, pt, unit)
        norm = math.hypot(g[0, 0], g[0, 1])
        if norm == 0.0:
            break
        out[k + 1, 0] = x - step * g[0, 0] / norm
        out[k + 1, 1] = y - step * g[0, 1] / norm
        k += 1
    return out[: k + 1].copy()


@njit(cache=True)
def field_at(
    phi: NDArray[np.float64], reach: NDArray[np.bool_], x: float, y: float, unit: float
) -> tuple[float, float, float]:
    """:func:`interpolate_field` at one grid point: (value, d/dcol, d/drow)."""
    pt = np.empty((1, 2))
    pt[0, 0] = x
    pt[0, 1] = y
    val, grad = interpolate_field(phi, reach, pt, unit)
    return val[0], grad[0, 0], grad[0, 1]
