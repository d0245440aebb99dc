"""Compiled repair of a fast-marching field after cells are blocked (numba).

Blocking cells only raises arrival times, and only of the cells whose value was computed, through
the upwind updates, from a blocked cell.  :func:`shadow` finds them: a cell depends on its smaller
neighbour along an axis when the upwind update used that axis (always for the smaller of the two
axes, for both when they differ by less than the cell's cost).  Their values are then recomputed
by marching from the unchanged cells around them (:func:`~qpshare.planning._wavefront.eikonal` on
a window, :func:`march`), which gives the values a full rebuild gives, in time proportional to
the shadow rather than the map; :func:`penalise` gives the cells that lost the goal their
off-plan values.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

from qpshare.planning import _wavefront


@njit(cache=True)
def _uses(
    t: NDArray[np.float64], cost: NDArray[np.float64], r: int, c: int, u: float, unit: float
) -> bool:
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
    return u <= lo + tol or abs(a - b) < cost[r, c] * unit + tol


@njit(cache=True)
def shadow(
    t: NDArray[np.float64],
    reach: NDArray[np.bool_],
    cost: NDArray[np.float64],
    seeds: NDArray[np.int64],
    unit: float,
) -> NDArray[np.int64]:
    """Reachable cells whose arrival time depends, through upwind updates, on a seed cell.

    Args:
        t: Arrival times of the reachable cells (rows, cols), in the unit of ``cost * unit``;
            other cells' values are ignored.
        reach: Reachable cells (rows, cols).
        cost: Cost per cell (rows, cols).
        seeds: Flat indices of the cells that were blocked.
        unit: Length of a cell in the unit of ``t``.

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
            if _uses(t, cost, r, c, tu, unit):
                mark[w] = True
                queue[tail] = w
                tail += 1
    return queue[n_seeds:tail].copy()


def _window(cells: NDArray[np.int64], shape: tuple[int, int]) -> tuple[int, int, int, int]:
    """Rows r0:r1 and columns c0:c1 of the box around flat cells, one cell wider each side."""
    rows, cols = shape
    r, c = cells // cols, cells % cols
    return (
        max(int(r.min()) - 1, 0),
        min(int(r.max()) + 2, rows),
        max(int(c.min()) - 1, 0),
        min(int(c.max()) + 2, cols),
    )


def _local_mask(
    cells: NDArray[np.int64], shape: tuple[int, int]
) -> tuple[slice, slice, NDArray[np.bool_]]:
    """The window around flat cells and the cells as a mask of it."""
    r0, r1, c0, c1 = _window(cells, shape)
    mask = np.zeros((r1 - r0, c1 - c0), dtype=bool)
    mask[cells // shape[1] - r0, cells % shape[1] - c0] = True
    return slice(r0, r1), slice(c0, c1), mask


def march(
    t: NDArray[np.float64],
    reach: NDArray[np.bool_],
    blocked: NDArray[np.bool_],
    cost: NDArray[np.float64],
    cells: NDArray[np.int64],
    unit: float,
) -> None:
    """Recompute arrival times [m] of flat cells (inf in t) from the reachable cells around them."""
    rs, cs, todo = _local_mask(cells, t.shape)
    todo &= ~blocked[rs, cs]
    known = reach[rs, cs]
    sub = np.where(known, t[rs, cs], np.inf)
    sources = np.flatnonzero(known & touches(todo, diagonal=False))
    if len(sources):
        _wavefront.eikonal(todo, np.ascontiguousarray(cost[rs, cs] * unit), sub, sources)
    inner = t[rs, cs]
    inner[todo] = sub[todo]


def penalise(t: NDArray[np.float64], cells: NDArray[np.int64], penalty: float) -> None:
    """Off-plan values for flat cells that lost the goal: nearest finite value plus the penalty."""
    rs, cs, todo = _local_mask(cells, t.shape)
    sub = np.ascontiguousarray(t[rs, cs])
    sub[todo] = np.inf
    sources = np.flatnonzero(np.isfinite(sub) & touches(todo))
    _wavefront.dijkstra(todo, np.full(sub.shape, penalty), sub, sources, True)
    inner = t[rs, cs]
    inner[todo] = sub[todo]


def touches(mask: NDArray[np.bool_], diagonal: bool = True) -> NDArray[np.bool_]:
    """Cells with an 8-neighbour (a 4-neighbour without ``diagonal``) in ``mask``."""
    padded = np.pad(mask, 1)
    out = np.zeros(mask.shape, dtype=bool)
    rows, cols = mask.shape
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            if (dr or dc) and (diagonal or not (dr and dc)):
                out |= padded[1 + dr : 1 + dr + rows, 1 + dc : 1 + dc + cols]
    return out
