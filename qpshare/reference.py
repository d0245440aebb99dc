"""Independent reference computations, for the tests and as baselines of the benchmarks.

They share no code with the kernels they check: plain numpy and scipy, written for clarity.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy import sparse
from scipy.sparse import csgraph

__all__ = ["csgraph_distances", "grid_graph"]


def grid_graph(
    blocked: NDArray[np.bool_], cost: NDArray[np.float64] | None = None
) -> sparse.csr_matrix:
    """The 8-connected graph of the free cells with the metric of the navigation function.

    An edge joins two free neighbouring cells; a diagonal edge only when both orthogonal cells
    beside it are free.  It costs its length [cells] times the mean of the two cells' costs.

    Args:
        blocked: Boolean array (rows, cols) of cells that cannot be entered.
        cost: Cost per cell length (rows, cols); 1 everywhere by default.

    Returns:
        Sparse adjacency matrix over the flat cell indices.
    """
    rows, cols = blocked.shape
    c = np.ones(blocked.shape) if cost is None else cost
    free = ~blocked
    idx = np.arange(rows * cols).reshape(rows, cols)
    src: list[NDArray[np.int64]] = []
    dst: list[NDArray[np.int64]] = []
    wgt: list[NDArray[np.float64]] = []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        r0, r1 = 0, rows - dr
        c0, c1 = max(0, -dc), cols - max(0, dc)
        a = (slice(r0, r1), slice(c0, c1))
        b = (slice(r0 + dr, r1 + dr), slice(c0 + dc, c1 + dc))
        ok = free[a] & free[b]
        length = 1.0
        if dr and dc:
            ok &= free[r0 + dr : r1 + dr, c0:c1] & free[r0:r1, c0 + dc : c1 + dc]
            length = math.sqrt(2.0)
        src.append(idx[a][ok])
        dst.append(idx[b][ok])
        wgt.append(length * 0.5 * (c[a][ok] + c[b][ok]))
    s = np.concatenate(src)
    d = np.concatenate(dst)
    w = np.concatenate(wgt)
    n = rows * cols
    return sparse.csr_matrix(
        (np.concatenate([w, w]), (np.concatenate([s, d]), np.concatenate([d, s]))), shape=(n, n)
    )


def csgraph_distances(
    blocked: NDArray[np.bool_], goal: tuple[int, int], cost: NDArray[np.float64] | None = None
) -> NDArray[np.float64]:
    """Shortest-path distances [cells] from a goal cell by scipy's Dijkstra on :func:`grid_graph`.

    Args:
        blocked: Boolean array (rows, cols) of cells that cannot be entered.
        goal: Goal cell (row, col).
        cost: Cost per cell length; 1 everywhere by default.

    Returns:
        Distances (rows, cols); ``inf`` where the goal cannot be reached.
    """
    graph = grid_graph(blocked, cost)
    rows, cols = blocked.shape
    d = csgraph.dijkstra(graph, directed=False, indices=goal[0] * cols + goal[1])
    return np.asarray(d).reshape(rows, cols)
