"""Compiled grid kernels (numba): distance transform, Dijkstra, field interpolation.

These are the hot loops behind :mod:`qpshare.planning.grid` and :mod:`qpshare.planning.navigation`.
They work in cell units on C-contiguous arrays and know nothing of the world frame.  scipy offers a
distance transform and a graph Dijkstra, but on a 2000 x 2000 grid its ``distance_transform_edt``
alone takes about 0.6 s and ``csgraph.dijkstra`` several seconds (``qpshare bench navfn`` measures
both), so the navigation function could not be built within its one-second budget with them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange
from numpy.typing import NDArray

_DR = np.array([-1, -1, -1, 0, 0, 1, 1, 1], dtype=np.int64)
_DC = np.array([-1, 0, 1, -1, 1, -1, 0, 1], dtype=np.int64)
_SQRT2 = math.sqrt(2.0)


@njit(cache=True)
def _edt_1d(
    f: NDArray[np.float64], out: NDArray[np.float64], v: NDArray[np.int64], z: NDArray[np.float64]
) -> None:
    # Felzenszwalb & Huttenlocher (2012): lower envelope of parabolas rooted at finite f only.
    n = f.shape[0]
    k = -1
    for q in range(n):
        if not math.isfinite(f[q]):
            continue
        fq = f[q] + q * q
        while k >= 0:
            p = v[k]
            s = (fq - (f[p] + p * p)) / (2.0 * (q - p))
            if s <= z[k]:
                k -= 1
            else:
                break
        k += 1
        v[k] = q
        if k == 0:
            z[k] = -np.inf
        else:
            p = v[k - 1]
            z[k] = (fq - (f[p] + p * p)) / (2.0 * (q - p))
        z[k + 1] = np.inf
    if k < 0:
        for q in range(n):
            out[q] = np.inf
        return
    j = 0
    for q in range(n):
        while z[j + 1] < q:
            j += 1
        p = v[j]
        out[q] = (q - p) * (q - p) + f[p]


@njit(cache=True, parallel=True)
def squared_edt(features: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Exact squared Euclidean distance from every cell to the nearest True cell [cells²].

    Args:
        features: Boolean array (rows, cols).

    Returns:
        Float array (rows, cols); ``inf`` everywhere when there is no True cell.
    """
    rows, cols = features.shape
    first = np.empty((cols, rows))
    for c in prange(cols):
        f = np.empty(rows)
        v = np.empty(rows, dtype=np.int64)
        z = np.empty(rows + 1)
        for r in range(rows):
            f[r] = 0.0 if features[r, c] else np.inf
        _edt_1d(f, first[c], v, z)
    across = np.ascontiguousarray(first.T)
    out = np.empty((rows, cols))
    for r in prange(rows):
        v = np.empty(cols, dtype=np.int64)
        z = np.empty(cols + 1)
        _edt_1d(across[r], out[r], v, z)
    return out


@njit(cache=True)
def _grow(buckets: NDArray[np.int32]) -> NDArray[np.int32]:
    n_buckets, cap = buckets.shape
    out = np.empty((n_buckets, 2 * cap), dtype=np.int32)
    out[:, :cap] = buckets
    return out


@njit(cache=True)
def _padded(
    passable: NDArray[np.bool_],
    cost: NDArray[np.float64],
    dist: NDArray[np.float64],
    sources: NDArray[np.int64],
) -> tuple[
    NDArray[np.bool_],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.int64],
    float,
    float,
]:
    """The grid with a border of impassable cells, as flat arrays, for the wavefront kernels.

    Returns:
        (passable, cost, distance, the 2-D distance array the flat one views, the sources' flat
        indices in the padded grid, the smallest and the largest cost among passable cells and
        sources).
    """
    rows, cols = passable.shape
    pc = cols + 2
    n = (rows + 2) * pc
    pas2 = np.zeros((rows + 2, pc), dtype=np.bool_)
    cst2 = np.ones((rows + 2, pc))
    flat2 = np.full((rows + 2, pc), np.inf)
    pas2[1:-1, 1:-1] = passable
    cst2[1:-1, 1:-1] = cost
    flat2[1:-1, 1:-1] = dist
    pas = pas2.reshape(n)
    cst = cst2.reshape(n)
    lo = np.inf
    hi = 0.0
    for i in range(n):
        if pas[i]:
            lo = min(lo, cst[i])
            hi = max(hi, cst[i])
    src = np.empty(sources.shape[0], dtype=np.int64)
    for i in range(sources.shape[0]):
        r = sources[i] // cols
        src[i] = (r + 1) * pc + 1 + sources[i] - r * cols
        lo = min(lo, cst[src[i]])
        hi = max(hi, cst[src[i]])
    return pas, cst, flat2.reshape(n), flat2, src, lo, hi


@njit(cache=True)
def _new_queue(spread: float, n: int) -> tuple[NDArray[np.int32], NDArray[np.int64], int]:
    """A circular bucket queue: enough buckets (a power of two) to hold ``spread`` bucket widths.

    Returns:
        (buckets, count per bucket, index mask).
    """
    n_buckets = 1
    while n_buckets < int(spread) + 2:
        n_buckets *= 2
    buckets = np.empty((n_buckets, max(1024, n // 4)), dtype=np.int32)
    return buckets, np.zeros(n_buckets, dtype=np.int64), n_buckets - 1


@njit(cache=True, inline="always")
def _push(
    buckets: NDArray[np.int32],
    count: NDArray[np.int64],
    mask: int,
    k: int,
    key: float,
    w: int,
) -> int:
    """File cell w under its bucket (never before the current one, k); the bucket's new size."""
    b = int(key)
    b = (b if b > k else k) & mask
    c = count[b]
    buckets[b, c] = w
    count[b] = c + 1
    return int(c + 1)


@njit(cache=True)
def _enqueue_sources(
    buckets: NDArray[np.int32],
    count: NDArray[np.int64],
    slot: int,
    order: NDArray[np.int64],
    si: int,
    k: int,
    flat: NDArray[np.float64],
    inv_width: float,
) -> tuple[NDArray[np.int32], int, int]:
    """Put the sources whose bucket has come into the current one.

    Returns:
        (buckets, possibly grown; index of the next source; number added).
    """
    added = 0
    while si < order.shape[0] and int(flat[order[si]] * inv_width) <= k:
        if count[slot] == buckets.shape[1]:
            buckets = _grow(buckets)
        buckets[slot, count[slot]] = order[si]
        count[slot] += 1
        added += 1
        si += 1
    return buckets, si, added


@njit(cache=True)
def dijkstra(
    passable: NDArray[np.bool_],
    cost: NDArray[np.float64],
    dist: NDArray[np.float64],
    sources: NDArray[np.int64],
    corner_cut: bool,
) -> None:
    """Exact multi-source shortest paths on the 8-connected grid, in place.

    The edge between neighbouring cells a and b costs ``|b - a| * (cost[a] + cost[b]) / 2`` with
    ``|b - a|`` 1 or sqrt(2) cells.  Only passable cells are entered; a source starts at its
    value in ``dist``.

    This is Dijkstra's algorithm with a bucket queue (Dial's algorithm) whose buckets are as wide
    as the lightest edge W: a cell whose distance lies in ``[kW, (k+1)W)`` has a predecessor below
    ``kW``, so it is final once the buckets before k are done, and the cells of one bucket may be
    settled in any order (first in, first out here, which follows the wavefront through memory).
    Every queue operation is O(1).

    Args:
        passable: Boolean array (rows, cols) of cells that may be entered.
        cost: Positive cost per cell length (rows, cols).
        dist: Array (rows, cols): the sources' values on entry, ``inf`` elsewhere; the distances
            on return.
        sources: Flat indices of the source cells.
        corner_cut: Allow a diagonal step when an orthogonal cell beside it is not passable.
    """
    if sources.shape[0] == 0:
        return
    pc = passable.shape[1] + 2
    pas, cst, flat, flat2, src, lo, hi = _padded(passable, cost, dist, sources)
    n = flat.shape[0]
    offsets = np.array([-pc - 1, -pc, -pc + 1, -1, 1, pc - 1, pc, pc + 1], dtype=np.int64)
    side_a = np.array([-1, 0, 1, 0, 0, -1, 0, 1], dtype=np.int64)
    side_b = np.array([-pc, 0, -pc, 0, 0, pc, 0, pc], dtype=np.int64)
    steps = np.array([_SQRT2, 1.0, _SQRT2, 1.0, 1.0, _SQRT2, 1.0, _SQRT2])
    width = lo
    inv_width = 1.0 / width
    buckets, count, mask = _new_queue(_SQRT2 * hi / width, n)
    cap = buckets.shape[1]
    order = src[np.argsort(flat[src])]
    fullest = 0
    diagonal = side_b != 0
    # 0: not passable, 1: passable and open, 2: settled
    state = pas.astype(np.uint8)
    uniform = lo == hi
    edge = steps * lo
    pending = 0
    si = 0
    k = int(flat[order[0]] * inv_width)
    while pending > 0 or si < order.shape[0]:
        if pending == 0:
            k = max(k, int(flat[order[si]] * inv_width))
        slot = k & mask
        buckets, si, added = _enqueue_sources(buckets, count, slot, order, si, k, flat, inv_width)
        cap = buckets.shape[1]
        fullest = max(fullest, count[slot])
        pending += added
        i = 0
        while i < count[slot]:
            u = buckets[slot, i]
            i += 1
            pending -= 1
            if state[u] == 2:
                continue
            state[u] = 2
            if fullest + 8 > cap:
                buckets = _grow(buckets)
                cap = buckets.shape[1]
            du = flat[u]
            cu = cst[u]
            for j in range(8):
                w = u + offsets[j]
                if state[w] != 1:
                    continue
                if (
                    diagonal[j]
                    and not corner_cut
                    and (state[u + side_a[j]] == 0 or state[u + side_b[j]] == 0)
                ):
                    continue
                nd = du + (edge[j] if uniform else steps[j] * 0.5 * (cu + cst[w]))
                if nd < flat[w]:
                    flat[w] = nd
                    fullest = max(fullest, _push(buckets, count, mask, k, nd * inv_width, w))
                    pending += 1
        count[slot] = 0
        fullest = count.max()
        k += 1
    dist[:, :] = flat2[1:-1, 1:-1]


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
    for k in range(8):
        rr = r + _DR[k]
        cc = c + _DC[k]
        if rr < 0 or rr >= rows or cc < 0 or cc >= cols:
            continue
        if own:
            if not reach[rr, cc]:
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
    # On the plan, prefer the central difference, which is not limited to eight directions,
    # wherever it is a descent direction within 60 degrees of the steepest discrete one.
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
def eikonal(
    passable: NDArray[np.bool_],
    cost: NDArray[np.float64],
    dist: NDArray[np.float64],
    sources: NDArray[np.int64],
) -> None:
    """Solve ``|∇T| = cost`` on the passable cells by fast marching, in place [cells].

    First-order upwind update on the 4-neighbourhood: with ``a`` and ``b`` the smaller known
    values along rows and columns, ``T = (a + b + sqrt(2 f² − (a − b)²)) / 2`` when
    ``|a − b| < f``, else ``min(a, b) + f``.  Every update exceeds its smaller neighbour by at
    least ``f / sqrt(2)``, so cells are accepted from a bucket queue of that width; a cell whose
    value still falls because of a neighbour accepted in the same bucket is reopened, so the
    result is the fixed point of the upwind scheme, as with a heap.

    Args:
        passable: Boolean array (rows, cols) of cells that may be entered.
        cost: Positive cost per cell length (rows, cols).
        dist: Array (rows, cols): the sources' values on entry, ``inf`` elsewhere; the arrival
            times on return.
        sources: Flat indices of the source cells.
    """
    if sources.shape[0] == 0:
        return
    pc = passable.shape[1] + 2
    pas, cst, flat, flat2, src, lo, hi = _padded(passable, cost, dist, sources)
    n = flat.shape[0]
    width = lo / _SQRT2
    inv_width = 1.0 / width
    buckets, count, mask = _new_queue(hi / width, n)
    cap = buckets.shape[1]
    fullest = 0
    offsets = np.array([-pc, -1, 1, pc], dtype=np.int64)
    order = src[np.argsort(flat[src])]
    pending = 0
    si = 0
    k = int(flat[order[0]] * inv_width)
    while pending > 0 or si < order.shape[0]:
        if pending == 0:
            k = max(k, int(flat[order[si]] * inv_width))
        slot = k & mask
        buckets, si, added = _enqueue_sources(buckets, count, slot, order, si, k, flat, inv_width)
        cap = buckets.shape[1]
        fullest = max(fullest, count[slot])
        pending += added
        i = 0
        while i < count[slot]:
            u = buckets[slot, i]
            i += 1
            pending -= 1
            if fullest + 4 > cap:
                buckets = _grow(buckets)
                cap = buckets.shape[1]
            for j in range(4):
                w = u + offsets[j]
                if not pas[w]:
                    continue
                a = min(flat[w - pc], flat[w + pc])
                b = min(flat[w - 1], flat[w + 1])
                f = cst[w]
                if abs(a - b) < f:
                    t = 0.5 * (a + b + math.sqrt(2.0 * f * f - (a - b) * (a - b)))
                else:
                    t = min(a, b) + f
                if t < flat[w] - 1e-12 * (1.0 + t):
                    flat[w] = t
                    fullest = max(fullest, _push(buckets, count, mask, k, t * inv_width, w))
                    pending += 1
        count[slot] = 0
        fullest = count.max()
        k += 1
    dist[:, :] = flat2[1:-1, 1:-1]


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
