"""The k nearest returns within a bound, as :meth:`scipy.spatial.cKDTree.query` finds them.

The tracker asks a handful of such queries of a few hundred returns every tick; the k-d tree
costs tens of µs a query in calls and bookkeeping.  :func:`nearest` buckets the points in
squares of the bound and measures each query against the 3 × 3 squares round it, with the
tree's own squared distance (Δx² + Δy², the point minus the query) and its strict test
(``d² < bound²``), so it finds the same neighbours.  Where the tree's answer depends on how it
is built (two of the k + 1 nearest at the same distance, or within rounding of each other or
of the bound, where the tree's pruning may keep or drop one) the query is put to the tree
itself, built on first need: the answer is the tree's in every case.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numba import njit
from numpy.typing import NDArray
from scipy.spatial import cKDTree

__all__ = ["TOL", "buckets", "nearest", "search"]

TOL = 1e-9
"""Relative closeness of two squared distances, or of one to the bound's square, that the tree
itself decides (its rounding is some 1e-16)."""


@njit(cache=True)
def buckets(
    points: NDArray[np.float64], bound: float, tol: float
) -> tuple[float, float, float, int, int, NDArray[np.int64], NDArray[np.int64]]:
    """The points (m > 0) in squares of at least the bound: origin, side, counts, CSR layout.

    Returns:
        (x0 [m], y0 [m], side h [m], nx, ny, start (nx ny + 1,), order (m,)): the points of
        square s = cy nx + cx are ``order[start[s]:start[s + 1]]``.
    """
    m = points.shape[0]
    x0 = points[0, 0]
    y0 = points[0, 1]
    x1 = x0
    y1 = y0
    for i in range(m):
        x0 = min(x0, points[i, 0])
        x1 = max(x1, points[i, 0])
        y0 = min(y0, points[i, 1])
        y1 = max(y1, points[i, 1])
    # squares at least the bound (with a margin far above rounding), at most 64 a side
    h = max(bound * (1.0 + tol), (x1 - x0) / 64.0, (y1 - y0) / 64.0, 1e-300)
    nx = int((x1 - x0) / h) + 1
    ny = int((y1 - y0) / h) + 1
    square = np.empty(m, dtype=np.int64)
    start = np.zeros(nx * ny + 1, dtype=np.int64)
    for i in range(m):
        cx = min(int((points[i, 0] - x0) / h), nx - 1)
        cy = min(int((points[i, 1] - y0) / h), ny - 1)
        square[i] = cy * nx + cx
        start[square[i] + 1] += 1
    for s in range(nx * ny):
        start[s + 1] += start[s]
    order = np.empty(m, dtype=np.int64)
    fill = start[:-1].copy()
    for i in range(m):
        order[fill[square[i]]] = i
        fill[square[i]] += 1
    return x0, y0, h, nx, ny, start, order


@njit(cache=True, inline="always")
def search(
    points: NDArray[np.float64],
    x0: float,
    y0: float,
    h: float,
    nx: int,
    ny: int,
    start: NDArray[np.int64],
    order: NDArray[np.int64],
    qx: float,
    qy: float,
    k: int,
    ub: float,
    tol: float,
    best_d: NDArray[np.float64],
    best_j: NDArray[np.int64],
) -> tuple[int, bool]:
    """The k + 1 nearest points with d² < ub of (qx, qy), into ``best_d`` (d²) and ``best_j``.

    Returns:
        How many were found (at most k + 1), and whether the tree must decide (two of them,
        or the k-th and the bound, within ``tol`` of each other).
    """
    fx = math.floor((qx - x0) / h)
    fy = math.floor((qy - y0) / h)
    if not (-1.0 <= fx <= nx and -1.0 <= fy <= ny):  # no square within the bound (or NaN)
        return 0, False
    cx = int(fx)
    cy = int(fy)
    found = 0
    for sy in range(max(cy - 1, 0), min(cy + 2, ny)):
        for sx in range(max(cx - 1, 0), min(cx + 2, nx)):
            s = sy * nx + sx
            for a in range(start[s], start[s + 1]):
                i = order[a]
                dx = points[i, 0] - qx
                dy = points[i, 1] - qy
                d = dx * dx + dy * dy
                if not d < ub:
                    continue
                if found <= k:
                    b = found
                    found += 1
                elif d < best_d[k] or (d == best_d[k] and i < best_j[k]):
                    b = k
                else:
                    continue
                while b > 0 and (best_d[b - 1] > d or (best_d[b - 1] == d and best_j[b - 1] > i)):
                    best_d[b] = best_d[b - 1]
                    best_j[b] = best_j[b - 1]
                    b -= 1
                best_d[b] = d
                best_j[b] = i
    kept = min(found, k)
    undecided = kept > 0 and best_d[kept - 1] >= ub * (1.0 - tol)
    for b in range(found - 1):
        if best_d[b + 1] <= best_d[b] * (1.0 + tol):
            undecided = True
    return found, undecided


@njit(cache=True)
def _nearest(
    points: NDArray[np.float64], queries: NDArray[np.float64], k: int, bound: float, tol: float
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.bool_], int]:
    """Distances (n, k) [m] (inf: none), indices (n, k) (m: none), undecided queries, count."""
    m = points.shape[0]
    n = queries.shape[0]
    dist = np.full((n, k), np.inf)
    index = np.full((n, k), m, dtype=np.int64)
    undecided = np.zeros(n, dtype=np.bool_)
    if m == 0 or n == 0:
        return dist, index, undecided, 0
    x0, y0, h, nx, ny, start, order = buckets(points, bound, tol)
    ub = bound * bound
    best_d = np.empty(k + 1)  # one more than asked: a tie at the k-th place shows
    best_j = np.empty(k + 1, dtype=np.int64)
    n_undecided = 0
    for q in range(n):
        found, tie = search(
            points,
            x0,
            y0,
            h,
            nx,
            ny,
            start,
            order,
            queries[q, 0],
            queries[q, 1],
            k,
            ub,
            tol,
            best_d,
            best_j,
        )
        for b in range(min(found, k)):
            dist[q, b] = math.sqrt(best_d[b])
            index[q, b] = best_j[b]
        undecided[q] = tie
        n_undecided += tie
    return dist, index, undecided, n_undecided


def nearest(
    points: NDArray[np.float64],
    queries: NDArray[np.float64],
    k: int,
    bound: float,
    tree: Callable[[], cKDTree],
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The k nearest of ``points`` within ``bound`` of each query, nearest first.

    Args:
        points: The points (m, 2) [m].
        queries: The query points (n, 2) [m], finite.
        k: How many neighbours, at least 1.
        bound: Only neighbours nearer than this count [m] (> 0).
        tree: The k-d tree of ``points``, for the queries whose answer is the tree's to give.

    Returns:
        Distances (n, k) [m], inf where fewer than k are within the bound, and the neighbours'
        indices into ``points`` (n, k), m where there is none: what
        ``cKDTree(points).query(queries, k=[1, ..., k], distance_upper_bound=bound)`` gives.
    """
    dist, index, undecided, n_undecided = _nearest(points, queries, int(k), float(bound), TOL)
    if n_undecided:
        d, j = tree().query(queries[undecided], k=list(range(1, k + 1)), distance_upper_bound=bound)
        dist[undecided] = d
        index[undecided] = j
    return dist, index
