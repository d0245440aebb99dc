"""Compiled exact ray casting (numba) against a grid, circles and segments, in grid units.

Everything here is in grid coordinates (cells): a cell (r, c) is the closed box
[c, c+1] x [r, r+1], so a ray that touches a box at a corner or along an edge hits it.  Circles
and segments are intersected in closed form, each only against the beams of the fan that can
reach it.

The grid is walked cell by cell (Amanatides & Woo) near occupied cells, and the cells that share
a crossed corner or a grazed edge are checked as well.  Free space is skipped by the distance
transform: from a cell far from every occupied box the ray jumps ahead by a distance it cannot
hit anything within (see :func:`free_space`) and the walk goes on from the cell it lands in.
The range returned is the crossing of the boundary the ray hits, computed from that boundary
and the ray's own origin, ``(boundary - origin) / direction`` as :func:`rays_vs_boxes
<qpshare.reference.rays_vs_boxes>` computes it: it does not depend on where the walk jumped.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from qpshare.planning._edt import squared_box_edt

_TIE = 1e-12

PAD = 2
JUMP = 3
"""Shortest jump [cells]: closer to an obstacle the walk goes cell by cell."""
_MARGIN = 0.75
"""Half a cell's diagonal and a bit [cells]: the farthest a point of a cell is from its centre."""


def pad(occupied: NDArray[np.bool_]) -> NDArray[np.uint8]:
    """The occupancy layout :func:`grid_clearance` reads: uint8 with a free border of PAD cells."""
    out = np.zeros((occupied.shape[0] + 2 * PAD, occupied.shape[1] + 2 * PAD), dtype=np.uint8)
    out[PAD:-PAD, PAD:-PAD] = occupied
    return out


def free_space(
    occupied: NDArray[np.bool_], squared: NDArray[np.float64] | None = None
) -> NDArray[np.uint8]:
    """The layout the ray caster walks: 0 on occupied cells, 1 + how far a ray may jump elsewhere.

    Padded with PAD free cells on every side like :func:`pad` (where the walk does not jump).
    On a free cell of the grid the value is ``1 + floor(d - 0.75)`` (at most 255), d the exact
    distance from the cell's centre to the nearest occupied box: no point of the cell is nearer
    than ``d - sqrt(1/2)`` to an occupied box, so a ray at any point of it may jump
    ``floor(d - 0.75)`` cells and lands at least 0.04 cells away from every occupied box.

    Args:
        occupied: Boolean array (rows, cols).
        squared: Its :func:`~qpshare.planning._edt.squared_box_edt` [cells²] when already
            computed; computed here when None.

    Returns:
        uint8 array (rows + 2 PAD, cols + 2 PAD).
    """
    occupied = np.ascontiguousarray(occupied, dtype=bool)
    if squared is None:
        squared = squared_box_edt(occupied)
    out = np.ones((occupied.shape[0] + 2 * PAD, occupied.shape[1] + 2 * PAD), dtype=np.uint8)
    _codes(occupied, squared, out[PAD:-PAD, PAD:-PAD])
    return out


@njit(cache=True)
def _codes(
    occupied: NDArray[np.bool_], squared: NDArray[np.float64], out: NDArray[np.uint8]
) -> None:
    for r in range(occupied.shape[0]):
        for c in range(occupied.shape[1]):
            if occupied[r, c]:
                out[r, c] = 0
            else:
                jump = math.floor(math.sqrt(min(squared[r, c], 1e6)) - _MARGIN)
                out[r, c] = 1 + min(max(jump, 0), 254)


@njit(cache=True)
def cast_grid(
    space: NDArray[np.uint8], x0: float, y0: float, dx: float, dy: float, max_t: float
) -> float:
    """Distance along a unit ray to the first occupied closed cell box, or ``inf``.

    Args:
        space: The grid as :func:`free_space` lays it out.
        x0: Ray origin, grid x (column direction) [cells], in the unpadded grid.
        y0: Ray origin, grid y (row direction) [cells], in the unpadded grid.
        dx: Unit direction, x component.
        dy: Unit direction, y component.
        max_t: Largest distance of interest [cells].

    Returns:
        The distance [cells], 0 when the origin touches an occupied box, ``inf`` when nothing is
        hit within ``max_t``.
    """
    rows = space.shape[0] - 2 * PAD
    cols = space.shape[1] - 2 * PAD
    return _walk(space.reshape(-1), rows, cols, x0, y0, dx, dy, max_t)


@njit(cache=True)
def _walk(
    flat: NDArray[np.uint8],
    rows: int,
    cols: int,
    x0: float,
    y0: float,
    dx: float,
    dy: float,
    max_t: float,
) -> float:
    # cast_grid on the flattened layout, which the fan flattens once for all its beams
    stride = cols + 2 * PAD
    sx = 1 if dx > 0.0 else (-1 if dx < 0.0 else 0)
    sy = 1 if dy > 0.0 else (-1 if dy < 0.0 else 0)
    idx = 1.0 / dx if sx != 0 else 0.0
    idy = 1.0 / dy if sy != 0 else 0.0
    # where the ray leaves the grid box for good (at most max_t)
    limit = max_t
    if sx > 0:
        limit = min(limit, (cols - x0) * idx)
    elif sx < 0:
        limit = min(limit, -x0 * idx)
    elif x0 < -1.0 or x0 > cols + 1.0:
        return np.inf
    if sy > 0:
        limit = min(limit, (rows - y0) * idy)
    elif sy < 0:
        limit = min(limit, -y0 * idy)
    elif y0 < -1.0 or y0 > rows + 1.0:
        return np.inf
    if limit < 0.0:
        return np.inf
    t = 0.0
    px = x0
    py = y0
    if x0 < -1.0 or y0 < -1.0 or x0 >= cols + 1.0 or y0 >= rows + 1.0:
        # origin outside the grid: start where the ray meets the grid box (clamped against
        # rounding), where the cells that touch the entry point are checked first
        if sx > 0 and x0 < 0.0:
            t = max(t, -x0 / dx)
        elif sx < 0 and x0 > cols:
            t = max(t, (cols - x0) / dx)
        if sy > 0 and y0 < 0.0:
            t = max(t, -y0 / dy)
        elif sy < 0 and y0 > rows:
            t = max(t, (rows - y0) / dy)
        if t > limit:
            return np.inf  # enters after it leaves: it misses the grid
        px = min(max(x0 + t * dx, 0.0), float(cols))
        py = min(max(y0 + t * dy, 0.0), float(rows))
    cx = int(math.floor(px))
    cy = int(math.floor(py))
    on_v = px == cx
    on_h = py == cy
    k = (cy + PAD) * stride + cx + PAD
    if (
        flat[k] == 0
        or (on_v and flat[k - 1] == 0)
        or (on_h and flat[k - stride] == 0)
        or (on_v and on_h and flat[k - stride - 1] == 0)
    ):
        return t
    graze_v = sx == 0 and on_v  # travelling along a vertical grid line
    graze_h = sy == 0 and on_h
    # the next crossings, for choosing the next cell only: a hit is timed from its boundary
    ox = 1 if sx > 0 else 0
    oy = 1 if sy > 0 else 0
    tx = (cx + ox - x0) * idx if sx != 0 else np.inf
    ty = (cy + oy - y0) * idy if sy != 0 else np.inf
    step_tx = abs(idx) if sx != 0 else np.inf
    step_ty = abs(idy) if sy != 0 else np.inf
    tol = _TIE * max(1.0, limit)
    stop = limit + tol
    kx = sx
    ky = sy * stride
    # the origin in padded cells, where every point the walk lands on is positive: int() floors
    xs = x0 + PAD
    ys = y0 + PAD
    while True:
        jump = flat[k]
        if jump > JUMP:
            # nothing within jump - 1 cells of any point of this cell: land there, and walk on
            # from the cell the ray is in (or, rounded, a neighbour: free too, as every cell
            # within 0.04 cells of the landing point is)
            t += jump - 1.0
            if t > stop:
                return np.inf
            cx = int(xs + t * dx) - PAD
            cy = int(ys + t * dy) - PAD
            # the cell whose crossings, as the walk times them, hold t: a nearly axial ray can
            # be a cell off from the rounded point for a long way
            if sx != 0:
                tx = (cx + ox - x0) * idx
                if tx <= t:
                    cx += sx
                    tx += step_tx
                elif tx - step_tx > t:
                    cx -= sx
                    tx -= step_tx
            if sy != 0:
                ty = (cy + oy - y0) * idy
                if ty <= t:
                    cy += sy
                    ty += step_ty
                elif ty - step_ty > t:
                    cy -= sy
                    ty -= step_ty
            k = (cy + PAD) * stride + cx + PAD
            continue
        if tx < ty - tol:
            t = tx
            if t > stop:
                return np.inf
            k += kx
            cx += sx
            tx += step_tx
            if flat[k] == 0 or (graze_h and flat[k - stride] == 0):
                return (cx + 1 - ox - x0) / dx
        elif ty < tx - tol:
            t = ty
            if t > stop:
                return np.inf
            k += ky
            cy += sy
            ty += step_ty
            if flat[k] == 0 or (graze_v and flat[k - 1] == 0):
                return (cy + 1 - oy - y0) / dy
        else:
            t = min(tx, ty)
            if t > stop:
                return np.inf
            hit = flat[k + kx] == 0 or flat[k + ky] == 0 or flat[k + kx + ky] == 0
            k += kx + ky
            cx += sx
            cy += sy
            tx += step_tx
            ty += step_ty
            if hit:
                return min((cx + 1 - ox - x0) / dx, (cy + 1 - oy - y0) / dy)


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
    space: NDArray[np.uint8],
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
        space: The grid as :func:`free_space` lays it out.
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
    far = (max_t + 1.0) * (max_t + 1.0)
    for k in range(segments.shape[0]):
        ax = segments[k, 0]
        ay = segments[k, 1]
        bx = segments[k, 2]
        by = segments[k, 3]
        # a segment whose bounding box is beyond max_t + 1 cannot give a range within max_t
        gap_x = max(min(ax, bx) - x0, x0 - max(ax, bx), 0.0)
        gap_y = max(min(ay, by) - y0, y0 - max(ay, by), 0.0)
        if gap_x * gap_x + gap_y * gap_y > far:
            continue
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
    flat = space.reshape(-1)
    rows, cols = space.shape[0] - 2 * PAD, space.shape[1] - 2 * PAD
    for i in range(n):
        limit = min(max_t, best[i])
        t = _walk(flat, rows, cols, x0, y0, dirx[i], diry[i], limit)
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
    space: NDArray[np.uint8],
    x0: float,
    y0: float,
    angles: NDArray[np.float64],
    max_t: float,
    circles: NDArray[np.float64],
    segments: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Exact ranges of rays at arbitrary angles (every ray against every shape).

    Args:
        space: The grid as :func:`free_space` lays it out.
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
    flat = space.reshape(-1)
    rows, cols = space.shape[0] - 2 * PAD, space.shape[1] - 2 * PAD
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
        best = min(best, _walk(flat, rows, cols, x0, y0, dx, dy, min(max_t, best)))
        out[i] = best if best <= max_t else np.inf
    return out
