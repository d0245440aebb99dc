"""Compiled exact ray casting (numba) against a grid, circles and segments, in grid units.

Everything here is in grid coordinates (cells): a cell (r, c) is the closed box
[c, c+1] x [r, r+1], so a ray that touches a box at a corner or along an edge hits it.  The grid
is walked cell by cell (Amanatides & Woo), each crossing time the first one computed from the
boundary where the walk (re)started plus whole cells, and the cells that share a crossed corner
or a grazed edge are checked as well.  Circles and segments are intersected in closed form, each
only against the beams of the fan that can reach it.

Empty space is skipped: a block of BLOCK x BLOCK cells with nothing in or next to it is crossed
in one step (the crossing times start again from the boundary where the ray leaves it), and the
block of a busy one is looked up only when the walk leaves it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

_TIE = 1e-12


PAD = 2
SHIFT = 5
BLOCK = 1 << SHIFT


@njit(cache=True)
def cast_grid(
    occ: NDArray[np.uint8],
    coarse: NDArray[np.uint8],
    x0: float,
    y0: float,
    dx: float,
    dy: float,
    max_t: float,
) -> float:
    """Distance along a unit ray to the first occupied closed cell box, or ``inf``.

    Args:
        occ: Occupancy (rows + 2 PAD, cols + 2 PAD), non-zero where occupied, with a border of
            PAD free cells around the grid (see :func:`pad`).
        coarse: Blocks of BLOCK x BLOCK cells, non-zero where the block or a cell next to it is
            occupied (see :func:`blocks`).
        x0: Ray origin, grid x (column direction) [cells], in the unpadded grid.
        y0: Ray origin, grid y (row direction) [cells], in the unpadded grid.
        dx: Unit direction, x component.
        dy: Unit direction, y component.
        max_t: Largest distance of interest [cells].

    Returns:
        The distance [cells], 0 when the origin touches an occupied box, ``inf`` when nothing is
        hit within ``max_t``.
    """
    rows = occ.shape[0] - 2 * PAD
    cols = occ.shape[1] - 2 * PAD
    return _walk(occ.reshape(-1), coarse, rows, cols, x0, y0, dx, dy, max_t)


@njit(cache=True, inline="always")
def _limit(x0: float, y0: float, dx: float, dy: float, rows: int, cols: int, t: float) -> float:
    # Where the ray leaves the grid box for good (at most t); negative when it never meets it.
    if dx > 0.0:
        t = min(t, (cols - x0) / dx)
    elif dx < 0.0:
        t = min(t, -x0 / dx)
    elif x0 < -1.0 or x0 > cols + 1.0:
        return -1.0
    if dy > 0.0:
        t = min(t, (rows - y0) / dy)
    elif dy < 0.0:
        t = min(t, -y0 / dy)
    elif y0 < -1.0 or y0 > rows + 1.0:
        return -1.0
    return t


@njit(cache=True)
def _walk(
    flat: NDArray[np.uint8],
    coarse: NDArray[np.uint8],
    rows: int,
    cols: int,
    x0: float,
    y0: float,
    dx: float,
    dy: float,
    max_t: float,
) -> float:
    # cast_grid on the flattened layouts, which the fan flattens once for all its beams
    stride = cols + 2 * PAD
    limit = _limit(x0, y0, dx, dy, rows, cols, max_t)
    if limit < 0.0:
        return np.inf
    t_off = 0.0
    cx = int(math.floor(x0))
    cy = int(math.floor(y0))
    if cx < -1 or cy < -1 or cx > cols or cy > rows:
        # origin outside the grid: march in to where the ray meets the grid box
        t_in = 0.0
        if dx > 0.0 and x0 < 0.0:
            t_in = max(t_in, -x0 / dx)
        elif dx < 0.0 and x0 > cols:
            t_in = max(t_in, (cols - x0) / dx)
        if dy > 0.0 and y0 < 0.0:
            t_in = max(t_in, -y0 / dy)
        elif dy < 0.0 and y0 > rows:
            t_in = max(t_in, (rows - y0) / dy)
        if t_in > limit:
            return np.inf  # enters after it leaves: it misses the grid
        # restart on the grid's boundary (clamped against rounding), where the cells that touch
        # the entry point are checked first
        x0, y0 = (
            min(max(x0 + t_in * dx, 0.0), float(cols)),
            min(max(y0 + t_in * dy, 0.0), float(rows)),
        )
        max_t -= t_in
        t_off = t_in
        limit = _limit(x0, y0, dx, dy, rows, cols, max_t)
        if limit < 0.0:
            return np.inf
        cx = int(math.floor(x0))
        cy = int(math.floor(y0))
    on_v = x0 == cx
    on_h = y0 == cy
    px = cx + PAD
    py = cy + PAD
    k = py * stride + px
    if (
        flat[k]
        or (on_v and flat[k - 1])
        or (on_h and flat[k - stride])
        or (on_v and on_h and flat[k - stride - 1])
    ):
        return 0.0 + t_off
    sx = 1 if dx > 0 else (-1 if dx < 0 else 0)
    sy = 1 if dy > 0 else (-1 if dy < 0 else 0)
    graze_v = sx == 0 and on_v  # travelling along a vertical grid line
    graze_h = sy == 0 and on_h
    tx = ((cx + 1) - x0) / dx if sx > 0 else ((cx - x0) / dx if sx < 0 else np.inf)
    ty = ((cy + 1) - y0) / dy if sy > 0 else ((cy - y0) / dy if sy < 0 else np.inf)
    step_tx = abs(1.0 / dx) if sx != 0 else np.inf
    step_ty = abs(1.0 / dy) if sy != 0 else np.inf
    tol = _TIE * max(1.0, limit)
    stop = limit + tol
    kx = sx
    ky = sy * stride
    while True:
        # skip a whole block when neither it nor the cells around it hold an obstacle
        if coarse[(cy + BLOCK) >> SHIFT, (cx + BLOCK) >> SHIFT] == 0:
            bx0 = ((cx + BLOCK) >> SHIFT) * BLOCK - BLOCK
            by0 = ((cy + BLOCK) >> SHIFT) * BLOCK - BLOCK
            ex = ((bx0 + BLOCK - x0) / dx if sx > 0 else (bx0 - x0) / dx) if sx != 0 else np.inf
            ey = ((by0 + BLOCK - y0) / dy if sy > 0 else (by0 - y0) / dy) if sy != 0 else np.inf
            te = min(ex, ey)
            if te > stop:
                return np.inf
            if ex < ey - tol:
                cx = bx0 + BLOCK if sx > 0 else bx0 - 1
                cy = min(max(int(math.floor(y0 + te * dy)), by0), by0 + BLOCK - 1)
            elif ey < ex - tol:
                cy = by0 + BLOCK if sy > 0 else by0 - 1
                cx = min(max(int(math.floor(x0 + te * dx)), bx0), bx0 + BLOCK - 1)
            else:
                cx = bx0 + BLOCK if sx > 0 else bx0 - 1
                cy = by0 + BLOCK if sy > 0 else by0 - 1
            tx = ((cx + 1) - x0) / dx if sx > 0 else ((cx - x0) / dx if sx < 0 else np.inf)
            ty = ((cy + 1) - y0) / dy if sy > 0 else ((cy - y0) / dy if sy < 0 else np.inf)
            k = (cy + PAD) * stride + cx + PAD
            continue
        # walk this busy block cell by cell; its block is looked up again only on leaving it
        bx0 = ((cx + BLOCK) >> SHIFT) * BLOCK - BLOCK
        by0 = ((cy + BLOCK) >> SHIFT) * BLOCK - BLOCK
        left_x = (bx0 + BLOCK - 1 - cx if sx > 0 else cx - bx0) if sx != 0 else BLOCK
        left_y = (by0 + BLOCK - 1 - cy if sy > 0 else cy - by0) if sy != 0 else BLOCK
        while left_x >= 0 and left_y >= 0:
            if tx < ty - tol:
                t = tx
                if t > stop:
                    return np.inf
                k += kx
                cx += sx
                tx += step_tx
                left_x -= 1
                hit = flat[k] != 0 or (graze_h and flat[k - stride] != 0)
            elif ty < tx - tol:
                t = ty
                if t > stop:
                    return np.inf
                k += ky
                cy += sy
                ty += step_ty
                left_y -= 1
                hit = flat[k] != 0 or (graze_v and flat[k - 1] != 0)
            else:
                t = min(tx, ty)
                if t > stop:
                    return np.inf
                hit = flat[k + kx] != 0 or flat[k + ky] != 0 or flat[k + kx + ky] != 0
                k += kx + ky
                cx += sx
                cy += sy
                tx += step_tx
                ty += step_ty
                left_x -= 1
                left_y -= 1
            if hit:
                return t + t_off


def pad(occupied: NDArray[np.bool_]) -> NDArray[np.uint8]:
    """The occupancy layout :func:`cast_grid` reads: uint8 with a free border of PAD cells."""
    out = np.zeros((occupied.shape[0] + 2 * PAD, occupied.shape[1] + 2 * PAD), dtype=np.uint8)
    out[PAD:-PAD, PAD:-PAD] = occupied
    return out


def blocks(occupied: NDArray[np.bool_]) -> NDArray[np.uint8]:
    """The coarse layout :func:`cast_grid` skips empty space with.

    Block (i, j) covers cells ``[(j-1) B, j B) x [(i-1) B, i B)`` (one block of margin before the
    grid, so cells from -B on have a block) and is 1 when an occupied cell lies in it or next to
    it: a ray inside an empty block can then touch no occupied box, not even at a corner.
    """
    rows, cols = occupied.shape
    grown = np.zeros((rows + 2, cols + 2), dtype=bool)
    for dr in (0, 1, 2):
        for dc in (0, 1, 2):
            grown[dr : dr + rows, dc : dc + cols] |= occupied
    # grown[r + 1, c + 1] covers cell (r, c) and its neighbours; place it at cell offset B
    nb_r = (rows + 2 * BLOCK) // BLOCK + 2
    nb_c = (cols + 2 * BLOCK) // BLOCK + 2
    canvas = np.zeros((nb_r * BLOCK, nb_c * BLOCK), dtype=bool)
    canvas[BLOCK - 1 : BLOCK - 1 + rows + 2, BLOCK - 1 : BLOCK - 1 + cols + 2] = grown
    out: NDArray[np.uint8] = np.asarray(
        canvas.reshape(nb_r, BLOCK, nb_c, BLOCK).any(axis=(1, 3)), dtype=np.uint8
    )
    return out


@njit(cache=True, inline="always")
def _ray_circle(
    x0: float, y0: float, dx: float, dy: float, cx: float, cy: float, r: float
) -> float:
    ox = x0 - cx
    oy = y0 - cy
    c = ox * ox + oy * oy - r * r
    if c <= 0.0:
        return 0.0
    b = ox * dx + oy * dy
    disc = b * b - c
    if disc < 0.0 or b > 0.0:
        return np.inf
    return -b - math.sqrt(disc)


@njit(cache=True, inline="always")
def _ray_segment(
    x0: float, y0: float, dx: float, dy: float, ax: float, ay: float, bx: float, by: float
) -> float:
    ex = bx - ax
    ey = by - ay
    wx = ax - x0
    wy = ay - y0
    denom = dx * ey - dy * ex
    if denom == 0.0:
        if wx * dy - wy * dx != 0.0:
            return np.inf
        ta = wx * dx + wy * dy
        tb = (bx - x0) * dx + (by - y0) * dy
        if ta < 0.0 and tb < 0.0:
            return np.inf
        if ta < 0.0 or tb < 0.0:
            return 0.0
        return min(ta, tb)
    t = (wx * ey - wy * ex) / denom
    s = (wx * dy - wy * dx) / denom
    if t < 0.0 or s < 0.0 or s > 1.0:
        return np.inf
    return t


@njit(cache=True)
def _beam_span(lo: float, width: float, base: float, da: float, n: int) -> tuple[int, int]:
    # Smallest index range covering the beams base + i da, i in [0, n), whose angle lies in
    # [lo, lo + width] modulo 2π, with a beam of margin on each side.
    if da <= 0.0 or n == 1:
        return 0, n - 1
    two_pi = 2.0 * math.pi
    first = n
    last = -1
    rel = (lo - base) % two_pi
    for shift in (0.0, two_pi):
        low = rel - shift
        h = low + width
        i0 = max(int(math.floor(low / da)) - 1, 0)
        i1 = min(int(math.ceil(h / da)) + 1, n - 1)
        if i0 <= i1 and h >= -da and low <= (n - 1) * da + da:
            first = min(first, i0)
            last = max(last, i1)
    return first, last


@njit(cache=True)
def cast_fan(
    occ: NDArray[np.uint8],
    coarse: NDArray[np.uint8],
    x0: float,
    y0: float,
    heading: float,
    a0: float,
    da: float,
    n: int,
    max_t: float,
    circles: NDArray[np.float64],
    segments: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Exact ranges of a fan of beams at angles ``heading + a0 + i da``, i in [0, n).

    Args:
        occ: Occupancy as :func:`pad` lays it out.
        coarse: Blocks as :func:`blocks` lays them out.
        x0: Origin, grid x [cells].
        y0: Origin, grid y [cells].
        heading: Heading of the sensor in the grid frame [rad].
        a0: Angle of the first beam relative to the heading [rad].
        da: Angle between beams [rad]; beams are tested against every shape when 0.
        n: Number of beams.
        max_t: Largest range [cells].
        circles: Array (k, 3) of (x, y, radius) [cells].
        segments: Array (m, 4) of (ax, ay, bx, by) [cells].

    Returns:
        Ranges (n,) [cells]: ``inf`` where nothing is hit within ``max_t``.
    """
    best = np.full(n, np.inf)
    dirx = np.empty(n)
    diry = np.empty(n)
    for i in range(n):
        a = heading + a0 + i * da
        dirx[i] = math.cos(a)
        diry[i] = math.sin(a)
    base = heading + a0
    for k in range(circles.shape[0]):
        cx = circles[k, 0]
        cy = circles[k, 1]
        r = circles[k, 2]
        dist = math.hypot(cx - x0, cy - y0)
        if dist - r > max_t:
            continue
        if dist <= r:
            i0, i1 = 0, n - 1
        else:
            mid = math.atan2(cy - y0, cx - x0)
            half = math.asin(r / dist)
            i0, i1 = _beam_span(mid - half, 2.0 * half, base, da, n)
        for i in range(i0, i1 + 1):
            t = _ray_circle(x0, y0, dirx[i], diry[i], cx, cy, r)
            if t < best[i]:
                best[i] = t
    for k in range(segments.shape[0]):
        ax = segments[k, 0]
        ay = segments[k, 1]
        bx = segments[k, 2]
        by = segments[k, 3]
        aa = math.atan2(ay - y0, ax - x0)
        ab = math.atan2(by - y0, bx - x0)
        span = ab - aa
        span -= 2.0 * math.pi * math.floor((span + math.pi) / (2.0 * math.pi))
        if abs(span) >= math.pi - 1e-9:
            i0, i1 = 0, n - 1
        else:
            lo = aa if span >= 0 else aa + span
            i0, i1 = _beam_span(lo, abs(span), base, da, n)
        for i in range(i0, i1 + 1):
            t = _ray_segment(x0, y0, dirx[i], diry[i], ax, ay, bx, by)
            if t < best[i]:
                best[i] = t
    flat = occ.reshape(-1)
    rows, cols = occ.shape[0] - 2 * PAD, occ.shape[1] - 2 * PAD
    for i in range(n):
        limit = min(max_t, best[i])
        t = _walk(flat, coarse, rows, cols, x0, y0, dirx[i], diry[i], limit)
        if t < best[i]:
            best[i] = t
        if best[i] > max_t:
            best[i] = np.inf
    return best


@njit(cache=True)
def grid_clearance(occ: NDArray[np.uint8], x0: float, y0: float, max_d: float) -> float:
    """Distance from a point to the nearest occupied closed cell box within ``max_d`` [cells].

    Args:
        occ: Occupancy as :func:`pad` lays it out.
        x0: Point, grid x [cells].
        y0: Point, grid y [cells].
        max_d: Search radius [cells].

    Returns:
        The distance [cells], ``inf`` when no occupied cell lies within ``max_d``.
    """
    rows = occ.shape[0] - 2 * PAD
    cols = occ.shape[1] - 2 * PAD
    c0 = max(int(math.floor(x0 - max_d)), 0)
    c1 = min(int(math.floor(x0 + max_d)), cols - 1)
    r0 = max(int(math.floor(y0 - max_d)), 0)
    r1 = min(int(math.floor(y0 + max_d)), rows - 1)
    best2 = max_d * max_d
    found = False
    for r in range(r0, r1 + 1):
        ddy = max(r - y0, 0.0, y0 - (r + 1))
        if ddy * ddy > best2:
            continue
        for c in range(c0, c1 + 1):
            if occ[r + PAD, c + PAD] == 0:
                continue
            ddx = max(c - x0, 0.0, x0 - (c + 1))
            d2 = ddx * ddx + ddy * ddy
            if d2 <= best2:
                best2 = d2
                found = True
    return math.sqrt(best2) if found else np.inf


@njit(cache=True)
def cast_rays(
    occ: NDArray[np.uint8],
    coarse: NDArray[np.uint8],
    x0: float,
    y0: float,
    angles: NDArray[np.float64],
    max_t: float,
    circles: NDArray[np.float64],
    segments: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Exact ranges of rays at arbitrary angles (every ray against every shape).

    Args:
        occ: Occupancy as :func:`pad` lays it out.
        coarse: Blocks as :func:`blocks` lays them out.
        x0: Origin, grid x [cells].
        y0: Origin, grid y [cells].
        angles: Ray directions in the grid frame (n,) [rad].
        max_t: Largest range [cells].
        circles: Array (k, 3) of (x, y, radius) [cells].
        segments: Array (m, 4) of (ax, ay, bx, by) [cells].

    Returns:
        Ranges (n,) [cells]: ``inf`` where nothing is hit within ``max_t``.
    """
    n = angles.shape[0]
    out = np.empty(n)
    flat = occ.reshape(-1)
    rows, cols = occ.shape[0] - 2 * PAD, occ.shape[1] - 2 * PAD
    for i in range(n):
        dx = math.cos(angles[i])
        dy = math.sin(angles[i])
        best = np.inf
        for k in range(circles.shape[0]):
            best = min(
                best, _ray_circle(x0, y0, dx, dy, circles[k, 0], circles[k, 1], circles[k, 2])
            )
        for k in range(segments.shape[0]):
            s = segments[k]
            best = min(best, _ray_segment(x0, y0, dx, dy, s[0], s[1], s[2], s[3]))
        best = min(best, _walk(flat, coarse, rows, cols, x0, y0, dx, dy, min(max_t, best)))
        out[i] = best if best <= max_t else np.inf
    return out
