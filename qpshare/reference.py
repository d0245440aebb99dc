"""Independent reference computations, for the tests and as baselines of the benchmarks.

They share no code with the kernels they check: plain numpy and scipy, written for clarity.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy import sparse
from scipy.sparse import csgraph

__all__ = ["bucket_fast_marching", "csgraph_distances", "grid_graph", "qp_tick_rows"]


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


def bucket_fast_marching(
    passable: NDArray[np.bool_], cost: NDArray[np.float64], dist: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Fast marching from the finite cells of ``dist`` that updates every neighbour, in Python.

    The navigation function's fast marching as first written, with no cell skipped: cells are
    accepted in first-in first-out order from buckets ``cost_min / sqrt(2)`` wide, and each
    accepted cell gives every passable 4-neighbour its first-order upwind update, kept when it
    is lower by more than 1e-12 relative (a kept value is filed again).  Values in cells.

    Args:
        passable: Boolean array (rows, cols) of cells that may be entered.
        cost: Positive cost per cell length (rows, cols).
        dist: The sources' values (finite) and ``inf`` elsewhere (rows, cols).

    Returns:
        The arrival times (rows, cols).
    """
    rows, cols = passable.shape
    t = dist.astype(float).copy()
    lo = float(min(cost[passable].min(initial=np.inf), cost[np.isfinite(t)].min(initial=np.inf)))
    inv_width = 1.0 / (lo / math.sqrt(2.0))
    sources = sorted(zip(*np.nonzero(np.isfinite(t)), strict=True), key=lambda rc: t[rc])
    buckets: dict[int, list[tuple[int, int]]] = {}

    def value(r: int, c: int) -> float:
        return float(t[r, c]) if 0 <= r < rows and 0 <= c < cols else math.inf

    k = int(t[sources[0]] * inv_width) if sources else 0
    while buckets or sources:
        if not buckets:
            k = max(k, int(t[sources[0]] * inv_width))
        queue = buckets.pop(k, [])
        while sources and int(t[sources[0]] * inv_width) <= k:  # a source joins its bucket's end
            r, c = sources.pop(0)
            queue.append((int(r), int(c)))
        i = 0
        while i < len(queue):
            ur, uc = queue[i]
            i += 1
            for wr, wc in ((ur - 1, uc), (ur, uc - 1), (ur, uc + 1), (ur + 1, uc)):
                if not (0 <= wr < rows and 0 <= wc < cols and passable[wr, wc]):
                    continue
                a = min(value(wr - 1, wc), value(wr + 1, wc))
                b = min(value(wr, wc - 1), value(wr, wc + 1))
                f = float(cost[wr, wc])
                if abs(a - b) < f:
                    new = 0.5 * (a + b + math.sqrt(2.0 * f * f - (a - b) * (a - b)))
                else:
                    new = min(a, b) + f
                if new < t[wr, wc] - 1e-12 * (1.0 + new):
                    t[wr, wc] = new
                    slot = max(int(new * inv_width), k)
                    if slot == k:
                        queue.append((wr, wc))
                    else:
                        buckets.setdefault(slot, []).append((wr, wc))
        k += 1
    return t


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


def rays_vs_boxes(
    occupied: NDArray[np.bool_], x0: float, y0: float, angles: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Brute force: distance along each ray to every occupied closed cell box, the smallest.

    Grid units: cell (r, c) is the box [c, c+1] x [r, r+1].  The slab test with a tolerance of
    1e-12, so a ray that touches a box at a corner or along an edge hits it.

    Args:
        occupied: Boolean array (rows, cols).
        x0: Ray origin, grid x [cells].
        y0: Ray origin, grid y [cells].
        angles: Ray directions in the grid frame (n,) [rad].

    Returns:
        Distances (n,) [cells], ``inf`` where no box is hit.
    """
    r, c = np.nonzero(occupied)
    out = np.full(angles.shape, np.inf)
    if len(r) == 0:
        return out
    for i, a in enumerate(angles):
        dx, dy = math.cos(a), math.sin(a)
        t_lo = np.full(len(r), -np.inf)
        t_hi = np.full(len(r), np.inf)
        for o, d, lo in ((x0, dx, c.astype(float)), (y0, dy, r.astype(float))):
            hi = lo + 1.0
            if d == 0.0:
                inside = (o >= lo) & (o <= hi)
                t_lo = np.where(inside, t_lo, np.inf)
                t_hi = np.where(inside, t_hi, -np.inf)
            else:
                ta, tb = (lo - o) / d, (hi - o) / d
                t_lo = np.maximum(t_lo, np.minimum(ta, tb))
                t_hi = np.minimum(t_hi, np.maximum(ta, tb))
        hit = (t_lo <= t_hi + 1e-12) & (t_hi >= 0.0)
        if hit.any():
            out[i] = float(np.maximum(t_lo[hit], 0.0).min())
    return out


def rays_vs_circles(
    x0: float, y0: float, angles: NDArray[np.float64], circles: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Closed-form ray-circle distances, the smallest per ray (0 from inside a circle)."""
    d = np.stack([np.cos(angles), np.sin(angles)], axis=1)[:, None, :]
    o = np.array([x0, y0]) - circles[None, :, :2]
    b = np.sum(o * d, axis=2)
    c = np.sum(o * o, axis=2) - circles[None, :, 2] ** 2
    disc = b * b - c
    with np.errstate(invalid="ignore"):
        t = np.where((disc >= 0) & (b <= 0), -b - np.sqrt(np.maximum(disc, 0.0)), np.inf)
    t = np.where(c <= 0, 0.0, t)
    out: NDArray[np.float64] = t.min(axis=1) if circles.shape[0] else np.full(len(angles), np.inf)
    return out


def rays_vs_segments(
    x0: float, y0: float, angles: NDArray[np.float64], segments: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Closed-form ray-segment distances, the smallest per ray (non-parallel pairs)."""
    if segments.shape[0] == 0:
        return np.full(len(angles), np.inf)
    dx, dy = np.cos(angles)[:, None], np.sin(angles)[:, None]
    ax, ay, bx, by = (segments[None, :, k] for k in range(4))
    ex, ey = bx - ax, by - ay
    wx, wy = ax - x0, ay - y0
    denom = dx * ey - dy * ex
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (wx * ey - wy * ex) / denom
        s = (wx * dy - wy * dx) / denom
    ok = (denom != 0) & (t >= 0) & (s >= 0) & (s <= 1)
    out: NDArray[np.float64] = np.where(ok, t, np.inf).min(axis=1)
    return out


def numpy_grid_traversal(
    occupied: NDArray[np.bool_], x0: float, y0: float, angles: NDArray[np.float64], max_t: float
) -> NDArray[np.float64]:
    """Exact grid ranges of many rays at once in plain numpy, no loop over rays or cells.

    The benchmark's baseline, written to be fast.  A ray first touches a closed cell box where
    it crosses a grid line, so every crossing of every ray with the vertical and the horizontal
    grid lines within ``max_t`` is computed as one array, the cells whose closed boxes hold each
    crossing point are looked up (both cells of a line the point lies on, within a tie tolerance
    of 1e-12 of the distance like the compiled caster), and the first crossing at an occupied
    cell is the range.

    Args:
        occupied: Boolean array (rows, cols).
        x0: Origin, grid x [cells], inside the grid box.
        y0: Origin, grid y [cells], inside the grid box.
        angles: Directions in the grid frame (n,) [rad].
        max_t: Largest distance [cells].

    Returns:
        Distances (n,) [cells], ``inf`` beyond ``max_t``.
    """
    rows, cols = occupied.shape
    width = cols + 2
    cells = np.zeros((rows + 2, width), dtype=bool)  # a free border: off the grid is free
    cells[1:-1, 1:-1] = occupied
    flat = cells.ravel()
    n = len(angles)
    d = (np.cos(angles)[:, None], np.sin(angles)[:, None])
    o = (x0, y0)
    size = (cols, rows)
    tol = 1e-12 * max(1.0, max_t)

    def span(p: NDArray[np.float64], axis: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        # padded indices of the lowest and highest cell along `axis` whose closed box holds the
        # coordinate p: both cells of a line within the tie tolerance or of the line a ray runs
        # exactly along
        eps = np.abs(d[axis]) * tol
        hi = np.floor(p + eps)
        lo = np.floor(p - eps)
        if o[axis] == math.floor(o[axis]):
            lo = np.where(d[axis] == 0.0, hi - 1.0, lo)
        top = float(size[axis])
        return (
            np.clip(lo, -1.0, top).astype(np.int64) + 1,
            np.clip(hi, -1.0, top).astype(np.int64) + 1,
        )

    on = [o[a] == math.floor(o[a]) for a in (0, 1)]
    c, r = int(math.floor(x0)) + 1, int(math.floor(y0)) + 1
    start = bool(cells[r, c] or (on[0] and cells[r, c - 1]) or (on[1] and cells[r - 1, c]))
    if start or (on[0] and on[1] and cells[r - 1, c - 1]):
        return np.zeros(n)
    best = np.full(n, np.inf)
    k = np.arange(int(math.ceil(max_t)) + 1, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        for axis in (0, 1):
            other = 1 - axis
            step = np.sign(d[axis])
            first = np.where(step > 0, math.floor(o[axis]) + 1.0, math.ceil(o[axis]) - 1.0)
            lines = first + step * k  # (n, K): the grid lines ahead, nearest first
            t = (lines - o[axis]) / d[axis]
            ok = (step != 0.0) & (t <= max_t) & (lines >= 0.0) & (lines <= size[axis])
            t = np.where(ok, t, 0.0)
            lo, hi = span(o[other] + t * d[other], other)
            at = np.where(ok, lines, 0.0).astype(np.int64)  # cells at - 1 and at (padded: +1)
            if axis == 0:  # a vertical line x = at: cells (lo..hi, at - 1..at)
                i0, i1 = lo * width + at, hi * width + at
                hit = flat[i0] | flat[i0 + 1] | flat[i1] | flat[i1 + 1]
            else:  # a horizontal line y = at: cells (at - 1..at, lo..hi)
                i0, i1 = at * width + lo, at * width + hi
                hit = flat[i0] | flat[i0 + width] | flat[i1] | flat[i1 + width]
            best = np.minimum(best, np.where(hit & ok, t, np.inf).min(axis=1))
    best[best > max_t] = np.inf
    return best


def qp2_brute_force(
    G: NDArray[np.float64], h: NDArray[np.float64], r: NDArray[np.float64], tol: float = 1e-9
) -> NDArray[np.float64] | None:
    """The projection of r onto ``{u : G u <= h}`` by enumerating every active set.

    The optimum of a 2-D projection is r itself, the projection onto one row's line, or the
    meeting point of two rows; this tries all of them and keeps the nearest feasible one.

    Args:
        G: Rows (m, 2).
        h: Bounds (m,).
        r: The point (2,).
        tol: Feasibility tolerance, relative to the size of the numbers.

    Returns:
        The optimum, or None when no candidate is feasible (an infeasible problem).
    """
    G = np.asarray(G, dtype=float).reshape(-1, 2)
    h = np.asarray(h, dtype=float).reshape(-1)
    cands = [np.asarray(r, dtype=float).reshape(1, 2)]
    norms = np.einsum("ij,ij->i", G, G)
    ok = norms > 0
    s = (G[ok] @ r - h[ok]) / norms[ok]
    cands.append(r - s[:, None] * G[ok])
    m = len(h)
    if m >= 2:
        i, j = np.triu_indices(m, 1)
        a11, a12, a21, a22 = G[i, 0], G[i, 1], G[j, 0], G[j, 1]
        det = a11 * a22 - a12 * a21
        good = det != 0
        x = (h[i] * a22 - a12 * h[j])[good] / det[good]
        y = (a11 * h[j] - a21 * h[i])[good] / det[good]
        cands.append(np.stack([x, y], axis=1))
    pts = np.vstack(cands)
    best: NDArray[np.float64] | None = None
    best_d = np.inf
    for start in range(0, len(pts), 4096):
        chunk = pts[start : start + 4096]
        res = chunk @ G.T - h
        scale = 1.0 + np.abs(chunk).sum(axis=1, keepdims=True) + np.abs(h)
        feas = np.all(res <= tol * scale, axis=1)
        if feas.any():
            d = np.sum((chunk[feas] - r) ** 2, axis=1)
            k = int(np.argmin(d))
            if d[k] < best_d:
                best_d = float(d[k])
                best = chunk[feas][k].copy()
    return best


def qp_tick_rows(
    q: NDArray[np.float64],
    theta: float,
    grad_phi: NDArray[np.float64] | None,
    u_h: NDArray[np.float64] | None,
    obstacles: NDArray[np.float64],
    unknown: NDArray[np.float64],
    nu_prev: NDArray[np.float64],
    dt: float,
    chair: tuple[float, float, float, float, float, float],
    delta: float,
    barrier_gain: float,
    c_min: float,
    phi: float,
    phi_limit: float,
    limits: bool,
) -> tuple[NDArray[np.float64], NDArray[np.float64], tuple[str, ...]]:
    """The hard rows of a QP coordinator's tick, as numpy expressions (DESIGN §2).

    Goal row (left out when the user's input is further than ``phi_limit`` from u_φ), one row
    per return with clearance below δ (two, turned by ±φ, when φ > 0), the unknown-space rows,
    and ``|ν| <= limits``, ``|ν − ν_prev| <= a dt`` through ν = J(θ)⁻¹u.

    Args:
        q: Controlled point [m].
        theta: Heading [rad].
        grad_phi: Scaled ∇φ [m/s], or None.
        u_h: The user's velocity [m/s], or None.
        obstacles: Returns (k, 2) [m].
        unknown: Unit normals (k, 2).
        nu_prev: Previous (v, ω).
        dt: Tick [s].
        chair: (radius, d, v_max, omega_max, a_max, alpha_max).
        delta: Activation distance [m].
        barrier_gain: α [1/s].
        c_min: Barrier clearance [m].
        phi: Turn of the swept rows [rad].
        phi_limit: Persistence cone [rad].
        limits: Whether to add the speed and acceleration rows.

    Returns:
        (G, h, labels).
    """
    radius, d, v_max, omega_max, a_max, alpha_max = chair
    Gs: list[NDArray[np.float64]] = []
    hs: list[NDArray[np.float64]] = []
    labels: list[str] = []
    if grad_phi is not None:
        dropped = False
        if u_h is not None and np.any(u_h):
            a, b = u_h, -grad_phi
            angle = math.atan2(abs(a[0] * b[1] - a[1] * b[0]), a[0] * b[0] + a[1] * b[1])
            dropped = angle >= phi_limit
        if not dropped:
            Gs.append(grad_phi.reshape(1, 2))
            hs.append(np.zeros(1))
            labels.append("goal")
    rel = obstacles - q
    dist = np.hypot(rel[:, 0], rel[:, 1])
    near = (dist - radius < delta) & (dist > 0.0)
    n = rel[near] / dist[near][:, None]
    b = barrier_gain * (dist[near] - radius - c_min) if barrier_gain > 0.0 else np.zeros(len(n))
    if phi == 0.0:
        Gs.append(n)
        hs.append(b)
        labels += ["obstacle"] * len(b)
    else:
        c, s = math.cos(phi), math.sin(phi)
        G = np.empty((2 * len(b), 2))
        G[0::2] = n @ np.array([[c, -s], [s, c]])  # rows (R(−φ) n)ᵀ
        G[1::2] = n @ np.array([[c, s], [-s, c]])
        Gs.append(G)
        hs.append(np.repeat(np.where(b > 0.0, b * c, b), 2))
        labels += ["obstacle"] * (2 * len(b))
    Gs.append(unknown)
    hs.append(np.zeros(len(unknown)))
    labels += ["unknown"] * len(unknown)
    if limits:
        Ji = np.array([[math.cos(theta), math.sin(theta)], [-math.sin(theta), math.cos(theta)]])
        Ji[1] /= d
        lim = np.array([v_max, omega_max])
        step = np.array([a_max, alpha_max]) * dt
        bands = (("speed", -lim, lim), ("acceleration", nu_prev - step, nu_prev + step))
        for name, lo, hi in bands:
            Gs.append(np.vstack([Ji, -Ji]))
            hs.append(np.concatenate([hi, -lo]))
            labels += [name] * 4
    return np.vstack(Gs), np.concatenate(hs), tuple(labels)
