"""Compiled repair of a fast-marching field after cells are blocked (numba).

Blocking cells only raises arrival times, and only of the cells whose value was computed, through
the upwind updates, from a blocked cell.  :func:`shadow` finds them: a cell depends on its smaller
neighbour along an axis when the upwind update used that axis (always for the smaller of the two
axes, for both when they differ by less than the cell's cost).  Their values are then recomputed
by marching from the unchanged cells around them (:func:`~qpshare.planning._wavefront.eikonal` on
a window), which gives exactly the values a full rebuild gives, in time proportional to the
shadow rather than the map.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray


@njit(cache=True)
def _uses(t: NDArray[np.float64], cost: NDArray[np.float64], r: int, c: int, u: float) -> bool:
    # Whether the upwind update of cell (r, c) used a neighbour of value u.
    rows, cols = t.shape
    a = np.inf
    if r > 0:
        a = min(a, t[r - 1, c])
    if r < rows - 1:
        a = min(a, t[r + 1, c])
    b = np.inf
    if c > 0:
        b = min(b, t[r, c - 1])
    if c < cols - 1:
        b = min(b, t[r, c + 1])
    tol = 1e-9 * (1.0 + abs(u))
    if u > a + tol and u > b + tol:
        return False
    lo = min(a, b)
    return u <= lo + tol or abs(a - b) < cost[r, c] + tol


@njit(cache=True)
def shadow(
    t: NDArray[np.float64],
    reach: NDArray[np.bool_],
    cost: NDArray[np.float64],
    seeds: NDArray[np.int64],
) -> NDArray[np.int64]:
    """Reachable cells whose arrival time depends, through upwind updates, on a seed cell.

    Args:
        t: Arrival times of the reachable cells [cells] (rows, cols); other cells' values are
            ignored.
        reach: Reachable cells (rows, cols).
        cost: Cost per cell (rows, cols).
        seeds: Flat indices of the cells that were blocked.

    Returns:
        Flat indices of the dependent cells (the seeds excluded), in no particular order.
    """
    rows, cols = t.shape
    mark = np.zeros(rows * cols, dtype=np.bool_)
    queue = np.empty(rows * cols, dtype=np.int64)
    head = 0
    tail = 0
    for s in seeds:
        if not mark[s]:
            mark[s] = True
            queue[tail] = s
            tail += 1
    n_seeds = tail
    dr = (-1, 1, 0, 0)
    dc = (0, 0, -1, 1)
    while head < tail:
        u = queue[head]
        head += 1
        ur = u // cols
        uc = u - ur * cols
        tu = t[ur, uc]
        for k in range(4):
            r = ur + dr[k]
            c = uc + dc[k]
            if r < 0 or r >= rows or c < 0 or c >= cols:
                continue
            w = r * cols + c
            if mark[w] or not reach[r, c] or t[r, c] <= tu:
                continue
            if _uses(t, cost, r, c, tu):
                mark[w] = True
                queue[tail] = w
                tail += 1
    return queue[n_seeds:tail].copy()
