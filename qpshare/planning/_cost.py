"""Compiled planner geometry (numba): distance, blocked cells and clearance cost in one pass.

From the squared box distance [cells²] of :func:`~qpshare.planning._edt.squared_box_edt`, the
navigation function needs the distance [m], the cells within the growth radius and the cost per
metre of path.  Computed here cell by cell with the same floating-point operations as the numpy
expressions they replace (``sqrt(sq) * res``, ``distance <= threshold`` and
``1 + weight * clip(1 - max(distance - grow, 0) / reach, 0, 1)``), so the results are bit for bit
theirs, without their full-size temporaries; the same kernel serves the window of a repair.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange
from numpy.typing import NDArray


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


_SERIAL_CELLS = 1 << 16
"""Grids up to this many cells are done in one thread: waking the other costs more."""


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
