"""Compiled planner geometry (numba): distance, blocked cells and clearance cost in one pass.

From the squared box distance [cells²] of :func:`~qpshare.planning._edt.squared_box_edt`, the
navigation function needs the distance [m], the cells within the growth radius and the cost per
metre of path.  Computed here cell by cell with the same floating-point operations as the numpy
expressions they replace (``sqrt(sq) * res``, ``distance <= threshold`` and
``1 + weight * clip(1 - max(distance - grow, 0) / reach, 0, 1)``), so the results are bit for bit
theirs, without their full-size temporaries.  :func:`geometry_of_occupied` takes the occupied
cells instead and does it row by row as the distance transform's second pass gives each row, for
a full build and for the window of a repair, with the cost range that fast marching needs and
without the distance itself, which planning needs only through the blocked cells and the cost.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange
from numpy.typing import NDArray

from qpshare.planning import _edt


@njit(cache=True, inline="always")
def _cost_of(distance: float, grow: float, weight: float, reach: float) -> float:
    clearance = max(distance - grow, 0.0)
    return 1.0 + weight * min(max(1.0 - clearance / reach, 0.0), 1.0)


@njit(cache=True)
def _geometry_row(
    squared: NDArray[np.float64],
    blocked: NDArray[np.bool_],
    cost: NDArray[np.float64],
    r: int,
    resolution: float,
    threshold: float,
    grow: float,
    weight: float,
    reach: float,
) -> None:
    for c in range(squared.shape[1]):
        d = math.sqrt(squared[r, c]) * resolution
        squared[r, c] = d
        blocked[r, c] = d <= threshold
        cost[r, c] = _cost_of(d, grow, weight, reach) if weight > 0.0 else 1.0


@njit(cache=True, parallel=True)
def _geometry_parallel(
    squared: NDArray[np.float64],
    blocked: NDArray[np.bool_],
    cost: NDArray[np.float64],
    resolution: float,
    threshold: float,
    grow: float,
    weight: float,
    reach: float,
) -> None:
    for r in prange(squared.shape[0]):
        _geometry_row(squared, blocked, cost, r, resolution, threshold, grow, weight, reach)


@njit(cache=True)
def _geometry_serial(
    squared: NDArray[np.float64],
    blocked: NDArray[np.bool_],
    cost: NDArray[np.float64],
    resolution: float,
    threshold: float,
    grow: float,
    weight: float,
    reach: float,
) -> None:
    for r in range(squared.shape[0]):
        _geometry_row(squared, blocked, cost, r, resolution, threshold, grow, weight, reach)


_SERIAL_CELLS = 1 << 20
"""Grids up to this many cells are done in one thread: waking the other costs more (see
:data:`qpshare.planning._edt._SERIAL_CELLS`)."""


def geometry(
    squared: NDArray[np.float64],
    resolution: float,
    threshold: float,
    grow: float,
    weight: float,
    reach: float,
) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.float64]]:
    """Distance [m], blocked cells and cost per metre from the squared box distance, in place.

    Args:
        squared: Squared distance to the nearest occupied square (rows, cols) [cells²];
            overwritten by the distance [m] and returned as it.
        resolution: Cell size [m].
        threshold: A cell is blocked when its distance is at most this [m].
        grow: Radius the obstacles are grown by [m]; the clearance is measured beyond it.
        weight: Extra cost per metre at zero clearance; with 0 the cost is 1 everywhere.
        reach: Clearance at which the extra cost vanishes [m]; positive when ``weight`` is.

    Returns:
        (distance [m], blocked, cost), each (rows, cols).
    """
    blocked = np.empty(squared.shape, dtype=np.bool_)
    cost = np.empty(squared.shape)
    kernel = _geometry_serial if squared.size <= _SERIAL_CELLS else _geometry_parallel
    kernel(squared, blocked, cost, resolution, threshold, grow, weight, reach)
    return squared, blocked, cost


@njit(cache=True)
def _occupied_row(
    near: NDArray[np.int32],
    r: int,
    c0: int,
    blocked: NDArray[np.bool_],
    cost: NDArray[np.float64],
    resolution: float,
    threshold: float,
    grow: float,
    weight: float,
    reach: float,
    cutoff: float,
) -> tuple[float, float]:
    # Row r's squared box distance over the whole width, then the geometry of its columns c0...
    # into the output rows; returns the smallest and the largest cost of its free cells.
    line = np.empty(near.shape[1])
    _edt.squared_row(near, r, line, True, cutoff)
    lo = np.inf
    hi = 0.0
    for c in range(blocked.shape[0]):
        d = math.sqrt(line[c0 + c]) * resolution
        b = d <= threshold
        blocked[c] = b
        k = _cost_of(d, grow, weight, reach) if weight > 0.0 else 1.0
        cost[c] = k
        if not b:
            lo = min(lo, k)
            hi = max(hi, k)
    return lo, hi


@njit(cache=True, parallel=True)
def _occupied_parallel(
    near: NDArray[np.int32],
    window: tuple[int, int, int, int],
    blocked: NDArray[np.bool_],
    cost: NDArray[np.float64],
    resolution: float,
    threshold: float,
    grow: float,
    weight: float,
    reach: float,
    cutoff: float,
) -> tuple[float, float]:
    r0, r1, c0, _c1 = window
    lows = np.empty(r1 - r0)
    highs = np.empty(r1 - r0)
    for i in prange(r1 - r0):
        lows[i], highs[i] = _occupied_row(
            near, r0 + i, c0, blocked[i], cost[i],
            resolution, threshold, grow, weight, reach, cutoff,
        )  # fmt: skip
    lo = np.inf
    hi = 0.0
    for i in range(r1 - r0):
        # A loop, not lows.min(): a reduction would be one more parallel region to wake.
        lo = min(lo, lows[i])
        hi = max(hi, highs[i])
    return lo, hi


@njit(cache=True)
def _occupied_serial(
    near: NDArray[np.int32],
    window: tuple[int, int, int, int],
    blocked: NDArray[np.bool_],
    cost: NDArray[np.float64],
    resolution: float,
    threshold: float,
    grow: float,
    weight: float,
    reach: float,
    cutoff: float,
) -> tuple[float, float]:
    r0, r1, c0, _c1 = window
    lo = np.inf
    hi = 0.0
    for i in range(r1 - r0):
        row_lo, row_hi = _occupied_row(
            near, r0 + i, c0, blocked[i], cost[i],
            resolution, threshold, grow, weight, reach, cutoff,
        )  # fmt: skip
        lo = min(lo, row_lo)
        hi = max(hi, row_hi)
    return lo, hi


def geometry_of_occupied(
    occupied: NDArray[np.bool_],
    resolution: float,
    threshold: float,
    grow: float,
    weight: float,
    reach: float,
    window: tuple[int, int, int, int] | None = None,
) -> tuple[NDArray[np.bool_], NDArray[np.float64], float, float]:
    """:func:`geometry` of the squared box distance to occupied cells, row by row as it comes.

    The blocked cells and the cost of :func:`geometry` of
    :func:`~qpshare.planning._edt.squared_box_edt`, bit for bit, in one pass after the
    transform's first instead of two more over the whole grid, without keeping the distance
    (planning needs it only through these), and with the range of the cost over the free cells,
    which fast marching needs.  The second pass leaves out the columns farther than the
    blocked cells and the reach of the cost (:func:`~qpshare.planning._edt.squared_row`): the
    cells beyond are free with cost 1 whatever their exact distance.

    Args:
        occupied: Boolean array (rows, cols) of occupied cells.
        resolution: Cell size [m].
        threshold: A cell is blocked when its distance is at most this [m].
        grow: Radius the obstacles are grown by [m]; the clearance is measured beyond it.
        weight: Extra cost per metre at zero clearance; with 0 the cost is 1 everywhere.
        reach: Clearance at which the extra cost vanishes [m]; positive when ``weight`` is.
        window: Rows and columns ``(r0, r1, c0, c1)`` of ``occupied`` to return (half-open);
            the whole grid by default.  The distance is still to every occupied cell.

    Returns:
        (blocked, cost, each of the window's shape; the smallest and the largest cost of its
        cells not blocked, inf and 0 when there are none).
    """
    rows, cols = occupied.shape
    box = (0, rows, 0, cols) if window is None else window
    r0, r1, c0, c1 = box
    # Beyond the blocked cells and the reach of the cost (two cells more, against rounding) a
    # cell's distance only has to be known to be greater: it is free and its cost is 1.
    far = (max(threshold, grow + reach if weight > 0.0 else 0.0) / resolution + 2.0) ** 2
    # The large arrays come from numpy, which asks for huge pages (fewer page faults).
    near = np.empty(occupied.shape, dtype=np.int32)
    blocked = np.empty((r1 - r0, c1 - c0), dtype=np.bool_)
    cost = np.empty((r1 - r0, c1 - c0))
    args = (resolution, threshold, grow, weight, reach, far)
    if occupied.size > _SERIAL_CELLS and r1 - r0 > 1:
        _edt.columns_into(occupied, near)
        lo, hi = _occupied_parallel(near, box, blocked, cost, *args)
    else:
        _edt.columns_serial_into(occupied, near)
        lo, hi = _occupied_serial(near, box, blocked, cost, *args)
    return blocked, cost, lo, hi
