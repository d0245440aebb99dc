"""Compiled exact solver (numba) of the 2-D projection QP ``min ½‖u − r‖² s.t. G u <= h``.

The feasible polygon is built by clipping a large box with every half-plane (Sutherland and
Hodgman, O(m k) for k polygon corners), each edge remembering the row it lies on.  The optimum
is then r itself, the projection of r onto the line of one edge, or a corner where two rows
meet; each candidate is recomputed in closed form from its rows, so clipping error does not
reach the answer, and the nearest candidate that satisfies every row wins.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

OPTIMAL = 0
INFEASIBLE = 1
NUMERICAL = 2


@njit(cache=True)
def _feasible(G: NDArray[np.float64], h: NDArray[np.float64], x: float, y: float) -> bool:
    scale = 1.0 + abs(x) + abs(y)
    for i in range(G.shape[0]):
        # written so that NaN anywhere is infeasible
        if not (G[i, 0] * x + G[i, 1] * y - h[i] <= 1e-12 * (scale + abs(h[i]))):
            return False
    return True


@njit(cache=True)
def solve(
    G: NDArray[np.float64], h: NDArray[np.float64], r: NDArray[np.float64]
) -> tuple[NDArray[np.float64], int, int, int]:
    """Exact projection of r onto ``{u : G u <= h}``.

    Args:
        G: Rows (m, 2).
        h: Bounds (m,).
        r: The point to project (2,).

    Returns:
        (u, status, i, j): the answer, OPTIMAL / INFEASIBLE / NUMERICAL, and the rows active at
        it (-1 for none).
    """
    m = G.shape[0]
    rx = r[0]
    ry = r[1]
    u = np.zeros(2)
    if not (math.isfinite(rx) and math.isfinite(ry)):
        return u, NUMERICAL, -1, -1
    for i in range(m):
        if not (math.isfinite(G[i, 0]) and math.isfinite(G[i, 1]) and not math.isnan(h[i])):
            return u, NUMERICAL, -1, -1
    if _feasible(G, h, rx, ry):
        u[0] = rx
        u[1] = ry
        return u, OPTIMAL, -1, -1
    big = 1.0 + abs(rx) + abs(ry)
    for i in range(m):
        n = math.hypot(G[i, 0], G[i, 1])
        if n == 0.0 or h[i] == -np.inf:
            if h[i] < 0.0:
                return u, INFEASIBLE, -1, -1
            continue
        if h[i] < np.inf:
            big = max(big, abs(h[i]) / n)
    big = min(big, 1e100) * 1e6
    cap = m + 5
    vx = np.empty(cap)
    vy = np.empty(cap)
    lab = np.empty(cap, dtype=np.int64)
    wx = np.empty(cap)
    wy = np.empty(cap)
    wl = np.empty(cap, dtype=np.int64)
    k = 4
    vx[0], vy[0], lab[0] = -big, -big, -1
    vx[1], vy[1], lab[1] = big, -big, -2
    vx[2], vy[2], lab[2] = big, big, -3
    vx[3], vy[3], lab[3] = -big, big, -4
    for i in range(m):
        gx = G[i, 0]
        gy = G[i, 1]
        hi = h[i]
        if (gx == 0.0 and gy == 0.0) or hi == np.inf:
            continue
        n = 0
        for j in range(k):
            j1 = j + 1 if j + 1 < k else 0
            ax, ay, bx, by = vx[j], vy[j], vx[j1], vy[j1]
            sa = gx * ax + gy * ay - hi
            sb = gx * bx + gy * by - hi
            if sa <= 0.0:
                wx[n], wy[n], wl[n] = ax, ay, lab[j]
                n += 1
                if sb > 0.0:
                    f = sa / (sa - sb)
                    wx[n], wy[n], wl[n] = ax + f * (bx - ax), ay + f * (by - ay), i
                    n += 1
            elif sb <= 0.0:
                f = sa / (sa - sb)
                wx[n], wy[n], wl[n] = ax + f * (bx - ax), ay + f * (by - ay), lab[j]
                n += 1
        if n == 0:
            return u, INFEASIBLE, -1, -1
        k = n
        vx[:k] = wx[:k]
        vy[:k] = wy[:k]
        lab[:k] = wl[:k]
    best = np.inf
    bi = -1
    bj = -1
    for e in range(k):
        i = lab[e]
        if i < 0:
            continue
        gx = G[i, 0]
        gy = G[i, 1]
        gg = gx * gx + gy * gy
        if not gg > 0.0:  # a denormal row's square underflows: no closed-form candidate
            continue
        s = (gx * rx + gy * ry - h[i]) / gg
        px = rx - s * gx
        py = ry - s * gy
        d = (px - rx) ** 2 + (py - ry) ** 2
        if d < best and _feasible(G, h, px, py):
            best = d
            u[0] = px
            u[1] = py
            bi = i
            bj = -1
    for e in range(k):
        i = lab[e - 1 if e > 0 else k - 1]
        j = lab[e]
        if i < 0 or j < 0 or i == j:
            continue
        a11, a12, a21, a22 = G[i, 0], G[i, 1], G[j, 0], G[j, 1]
        det = a11 * a22 - a12 * a21
        if det == 0.0:
            continue
        px = (h[i] * a22 - a12 * h[j]) / det
        py = (a11 * h[j] - a21 * h[i]) / det
        d = (px - rx) ** 2 + (py - ry) ** 2
        if d < best and _feasible(G, h, px, py):
            best = d
            u[0] = px
            u[1] = py
            bi = i
            bj = j
    if bi < 0:
        # no closed-form candidate passed the check: nearest point of the clipped polygon
        for e in range(k):
            e1 = e + 1 if e + 1 < k else 0
            ex = vx[e1] - vx[e]
            ey = vy[e1] - vy[e]
            ee = ex * ex + ey * ey
            t = 0.0 if ee == 0.0 else ((rx - vx[e]) * ex + (ry - vy[e]) * ey) / ee
            t = min(max(t, 0.0), 1.0)
            px = vx[e] + t * ex
            py = vy[e] + t * ey
            d = (px - rx) ** 2 + (py - ry) ** 2
            if d < best:
                best = d
                u[0] = px
                u[1] = py
        return u, NUMERICAL, -1, -1
    return u, OPTIMAL, bi, bj
