"""Compiled kernels of the obstacle layer (numba): ray tracing, evidence, nearest squares.

Cell units on C-contiguous arrays; a grid point (x, y) is (column, row) with cell (r, c) spanning
[c, c+1) x [r, r+1), as in :meth:`~qpshare.planning.grid.OccupancyGrid.world_to_grid`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray


@njit(cache=True)
def _decayed(
    evidence: NDArray[np.float32], stamp: NDArray[np.float64], i: int, t: float, rate: float
) -> float:
    """The cell's log-odds now: positive evidence fades toward 0 at ``rate`` per second."""
    e = float(evidence[i])
    if e > 0.0 and rate > 0.0:
        e *= math.exp(-rate * (t - stamp[i]))
    return e


@njit(cache=True, inline="always")
def _to_grid(frame: NDArray[np.float64], x: float, y: float) -> tuple[float, float]:
    """Grid coordinates (column, row) [cells] of a world point [m], as the grid computes them."""
    rc, rs, gx0, gy0, res = frame[0], frame[1], frame[2], frame[3], frame[4]
    return (rc * (x - gx0) + rs * (y - gy0)) / res, ((-rs) * (x - gx0) + rc * (y - gy0)) / res


@njit(cache=True, inline="always")
def _held(
    evidence: NDArray[np.float32],
    stamp: NDArray[np.float64],
    i: int,
    t: float,
    rate: float,
    threshold: float,
) -> bool:
    """Whether the layer holds cell i occupied now (the stored log-odds bound the decayed ones)."""
    return bool(evidence[i] >= threshold and _decayed(evidence, stamp, i, t, rate) >= threshold)


@njit(cache=True, inline="always")
def _explained(
    static: NDArray[np.bool_],
    near: NDArray[np.bool_],
    reach: int,
    x: float,
    y: float,
    explain: float,
) -> bool:
    """Whether a grid point lies within ``explain`` [cells] of a static occupied square.

    ``near`` marks the cells with a static cell within ``reach = ceil(explain) + 1`` rows and
    columns; elsewhere no square is that close and nothing needs measuring.
    """
    rows, cols = static.shape
    c0 = int(math.floor(x))
    r0 = int(math.floor(y))
    inside = 0 <= r0 < rows and 0 <= c0 < cols
    if inside and not near[r0, c0]:
        return False
    if inside and static[r0, c0]:  # on a known wall (half the returns): at distance 0
        return True
    for r in range(max(r0 - reach, 0), min(r0 + reach + 1, rows)):
        for c in range(max(c0 - reach, 0), min(c0 + reach + 1, cols)):
            if static[r, c]:
                dx = max(c - x, 0.0, x - c - 1.0)
                dy = max(r - y, 0.0, y - r - 1.0)
                # hypot(d, 0) is d, and hypot(dx, dy) >= max(dx, dy): hypot only when it decides
                if dx == 0.0 or dy == 0.0:
                    if max(dx, dy) <= explain:
                        return True
                elif max(dx, dy) <= explain and math.hypot(dx, dy) <= explain:
                    return True
    return False


STATIC = -np.inf
"""The log-odds the layer stores for a static cell: never occupied, never decayed, never traced."""


@njit(cache=True)
def integrate_scans(
    static: NDArray[np.bool_],
    near: NDArray[np.bool_],
    unseen: NDArray[np.bool_],
    evidence: NDArray[np.float32],
    stamp: NDArray[np.float64],
    sensors: NDArray[np.float64],
    starts: NDArray[np.int64],
    ranges: NDArray[np.float64],
    angles: NDArray[np.float64],
    frame: NDArray[np.float64],
    t: float,
    rate: float,
    l_hit: float,
    l_miss: float,
    l_min: float,
    l_max: float,
    threshold: float,
    explain: float,
    l_seen: float,
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64], int]:
    """Clear every cell the beams of several scans cross and mark every unexplained return.

    Scan s has the beams ``starts[s]`` to ``starts[s + 1]``, taken from ``sensors[s]``; the scans
    are integrated in turn, and ``nan`` ranges are skipped.  A beam ends at its range, at
    ``range_max`` for ``+inf`` (no return) and at ``range_min`` for ``-inf`` (a return too close
    to measure).  The cells it crosses before the end lose ``l_miss`` of log-odds, and on a return
    the end cell gains ``l_hit`` unless the return lies within ``explain`` of a static occupied
    square (then it is the known wall, seen with noise, and the layer learns nothing from
    it).  Static occupied cells hold :data:`STATIC` and never change; a cell crossed at the lower
    clamp is left as it is (its stamp is read only while its log-odds are positive).  An unknown
    cell of the static map is unseen space, blocked like a wall, until beams have crossed it
    enough for its log-odds to fall to ``-l_seen``: then it is seen free (``unseen`` and
    ``static`` lose it) and from then on a layer cell like any other.  The cell a return ends in is
    not crossed, so an unknown cell that gives returns stays unseen.

    Args:
        static: Static occupied cells and unseen unknown ones (rows, cols), updated in place.
        near: Cells with a static cell within ``ceil(explain) + 1`` rows and columns (rows, cols).
        unseen: Unknown cells of the static map that no beams have shown free (rows, cols),
            updated in place.
        evidence: Log-odds of the layer, flat (rows * cols,), :data:`STATIC` at static cells,
            updated in place.
        stamp: Time of each cell's last update, flat [s], updated in place.
        sensors: Each scan's sensor x [m], y [m], range_min [m], range_max [m] and heading [rad]
            (m, 5).
        starts: First beam of each scan and the number of beams (m + 1,).
        ranges: Range of each beam (n,) [m]; ``nan`` ones are skipped.
        angles: Each beam's angle in its sensor's frame (n,) [rad].
        frame: The grid's cos yaw, sin yaw, origin x [m], origin y [m] and resolution [m] (5,).
        t: Time now [s].
        rate: Decay rate of positive evidence [1/s].
        l_hit: Log-odds added by a return.
        l_miss: Log-odds removed by a beam passing through.
        l_min: Lower clamp of the log-odds.
        l_max: Upper clamp of the log-odds.
        threshold: Log-odds at and above which a cell counts as occupied.
        explain: Distance to the static map within which a return is the known wall [cells].
        l_seen: Log-odds at and below which an unknown cell is seen free (> 0).

    Returns:
        (flat indices of cells that became occupied, of cells that stopped being occupied, the
        world points (k, 2) [m] of the returns the static map does not explain, in beam order,
        the number of unknown cells seen free);
        each scan adds its cells
        in beam order, or ``[-1]`` when more of its cells changed than it keeps track of
        (``8 n + 64`` for n beams that are not ``nan``).
    """
    rows, cols = static.shape
    n = 0
    for b in range(ranges.shape[0]):
        n += not math.isnan(ranges[b])
    m = sensors.shape[0]
    floor_ = np.float32(l_min)  # what the clamp reads back as
    reach = int(math.ceil(explain)) + 1
    became = np.empty(8 * n + 64 * m + 1, dtype=np.int64)
    left = np.empty(8 * n + 64 * m + 1, dtype=np.int64)
    n_became_all = 0
    n_left_all = 0
    n_seen = 0
    returns = np.empty((n, 2))
    n_returns = 0
    for s in range(m):
        sx = sensors[s, 0]
        sy = sensors[s, 1]
        heading = sensors[s, 4]
        ox, oy = _to_grid(frame, sx, sy)
        cap = 64
        for b in range(starts[s], starts[s + 1]):
            cap += 0 if math.isnan(ranges[b]) else 8
        b0 = n_became_all
        l0 = n_left_all
        n_became = 0
        n_left = 0
        for b in range(starts[s], starts[s + 1]):
            length = ranges[b]
            if math.isnan(length):
                continue
            hit_b = length != np.inf
            if not math.isfinite(length):
                length = sensors[s, 2] if length < 0 else sensors[s, 3]
            a = angles[b] + heading
            wx = sx + length * math.cos(a)
            wy = sy + length * math.sin(a)
            ex, ey = _to_grid(frame, wx, wy)
            end_c = int(math.floor(ex))
            end_r = int(math.floor(ey))
            mark = hit_b and not _explained(static, near, reach, ex, ey, explain)
            if mark:
                returns[n_returns, 0] = wx
                returns[n_returns, 1] = wy
                n_returns += 1
            # Amanatides & Woo: walk the cells the segment crosses, in order.
            c = int(math.floor(ox))
            r = int(math.floor(oy))
            dx = ex - ox
            dy = ey - oy
            step_c = 1 if dx > 0 else -1
            step_r = 1 if dy > 0 else -1
            t_dc = abs(1.0 / dx) if dx != 0.0 else np.inf
            t_dr = abs(1.0 / dy) if dy != 0.0 else np.inf
            t_c = ((c + 1 - ox) if dx > 0 else (ox - c)) * t_dc if dx != 0.0 else np.inf
            t_r = ((r + 1 - oy) if dy > 0 else (oy - r)) * t_dr if dy != 0.0 else np.inf
            guard = abs(end_c - c) + abs(end_r - r) + 2
            # the walk stays in the box of its end cells: inside the grid when both ends are
            inside = 0 <= r < rows and 0 <= c < cols and 0 <= end_r < rows and 0 <= end_c < cols
            while guard > 0:
                guard -= 1
                last = c == end_c and r == end_r
                if inside or (0 <= r < rows and 0 <= c < cols):
                    i = r * cols + c
                    stored = evidence[np.uint64(i)]  # i >= 0: no wraparound test per cell
                    if (stored != floor_ or last) and stored != STATIC:
                        before = float(stored)
                        if before > 0.0 and rate > 0.0:
                            before *= math.exp(-rate * (t - stamp[i]))
                        if last and mark:
                            after = min(before + l_hit, l_max)
                        elif last and hit_b:
                            after = before
                        else:
                            after = max(before - l_miss, l_min)
                        evidence[i] = after
                        stamp[i] = t
                        if after <= -l_seen and unseen[r, c]:
                            unseen[r, c] = False
                            static[r, c] = False
                            n_seen += 1
                        if before < threshold <= after:
                            if n_became < cap:
                                became[b0 + n_became] = i
                            n_became += 1
                        elif after < threshold <= before:
                            if n_left < cap:
                                left[l0 + n_left] = i
                            n_left += 1
                if last:
                    break
                # the same steps as an if/else on t_c < t_r, as selects (that branch is a coin toss)
                along_c = t_c < t_r
                if (t_c if along_c else t_r) > 1.0:
                    break
                t_c = t_c + t_dc if along_c else t_c
                t_r = t_r if along_c else t_r + t_dr
                c += step_c if along_c else 0
                r += 0 if along_c else step_r
        if n_became > cap or n_left > cap:  # more than the buffers hold: report every cell
            became[b0] = -1
            left[l0] = -1
            n_became_all = b0 + 1
            n_left_all = l0 + 1
        else:
            n_became_all = b0 + n_became
            n_left_all = l0 + n_left
    return (
        became[:n_became_all].copy(),
        left[:n_left_all].copy(),
        returns[:n_returns].copy(),
        n_seen,
    )


@njit(cache=True)
def occupied_now(
    evidence: NDArray[np.float32],
    stamp: NDArray[np.float64],
    t: float,
    rate: float,
    threshold: float,
) -> NDArray[np.bool_]:
    """Cells whose decayed log-odds are at or above the threshold, flat (rows * cols,)."""
    out = np.zeros(evidence.shape, dtype=np.bool_)
    for i in range(evidence.size):
        if _held(evidence, stamp, i, t, rate, threshold):
            out[i] = True
    return out


@njit(cache=True)
def borne_out(
    points: NDArray[np.float64],
    evidence: NDArray[np.float32],
    stamp: NDArray[np.float64],
    near: NDArray[np.bool_],
    t: float,
    rate: float,
    threshold: float,
    frame: NDArray[np.float64],
) -> NDArray[np.bool_]:
    """Whether each return is borne out: off the map, away from it, or in a cell held occupied.

    Args:
        points: World points (k, 2) [m].
        evidence: Log-odds of the layer, flat (rows * cols,).
        stamp: Time of each cell's last update, flat [s].
        near: Cells near a static one, where a return may be a known wall's noise (rows, cols).
        t: Time now [s].
        rate: Decay rate [1/s].
        threshold: Occupied log-odds.
        frame: The grid's cos yaw, sin yaw, origin x [m], origin y [m] and resolution [m] (5,).

    Returns:
        Booleans (k,).
    """
    rows, cols = near.shape
    out = np.ones(points.shape[0], dtype=np.bool_)
    for k in range(points.shape[0]):
        x, y = _to_grid(frame, points[k, 0], points[k, 1])
        if not (0.0 <= x < cols and 0.0 <= y < rows):  # off the map (NaN too)
            continue
        c = int(math.floor(x))
        r = int(math.floor(y))
        i = r * cols + c
        if near[r, c] and not _held(evidence, stamp, i, t, rate, threshold):
            out[k] = False
    return out


@njit(cache=True)
def nearest_squares(
    static: NDArray[np.bool_],
    evidence: NDArray[np.float32],
    stamp: NDArray[np.float64],
    t: float,
    rate: float,
    threshold: float,
    qx: float,
    qy: float,
    reach: float,
    frame: NDArray[np.float64],
    presume: int,
) -> NDArray[np.float64]:
    """Nearest points of the static rim squares and the layer's occupied squares near a point.

    Args:
        static: Static occupied cells and unseen unknown ones (rows, cols); of these only the
            rim (a 4-neighbour in the grid not static) counts, the others are never the nearest
            point of an obstacle from free space.
        evidence: Log-odds of the layer, flat (rows * cols,).
        stamp: Time of each cell's last update, flat [s].
        t: Time now [s].
        rate: Decay rate [1/s].
        threshold: Occupied log-odds.
        qx: World x of the point [m].
        qy: World y of the point [m].
        reach: Distance within which squares count [cells].
        frame: The grid's cos yaw, sin yaw, origin x [m], origin y [m] and resolution [m] (5,).
        presume: A cell within this many cells (8-neighbourhood rings) of an occupied layer
            cell that no beam has shown free (log-odds at or above 0) counts as occupied too
            [cells]; 0 presumes nothing.

    Returns:
        World points (k, 2) [m], one per square within reach: the square's point nearest q.
    """
    rows, cols = static.shape
    rc, rs, gx0, gy0, res = frame[0], frame[1], frame[2], frame[3], frame[4]
    x, y = _to_grid(frame, qx, qy)
    k = int(math.ceil(reach)) + 1
    c0 = int(math.floor(x))
    r0 = int(math.floor(y))
    # the window's cells: held occupied by the layer, and within ``presume`` of one that is
    # (read in a margin of ``presume`` cells round the window)
    lo_r, hi_r = max(r0 - k, 0), min(r0 + k + 1, rows)
    lo_c, hi_c = max(c0 - k, 0), min(c0 + k + 1, cols)
    held = np.zeros((max(hi_r - lo_r, 0), max(hi_c - lo_c, 0)), dtype=np.bool_)
    grown = np.zeros_like(held)
    for r in range(max(lo_r - presume, 0), min(hi_r + presume, rows)):
        for c in range(max(lo_c - presume, 0), min(hi_c + presume, cols)):
            i = r * cols + c
            if not _held(evidence, stamp, i, t, rate, threshold):
                continue
            if lo_r <= r < hi_r and lo_c <= c < hi_c:
                held[r - lo_r, c - lo_c] = True
            grown[
                max(r - presume - lo_r, 0) : max(r + presume + 1 - lo_r, 0),
                max(c - presume - lo_c, 0) : max(c + presume + 1 - lo_c, 0),
            ] = True
    out = np.empty(((2 * k + 1) * (2 * k + 1), 2))
    m = 0
    for r in range(lo_r, hi_r):
        for c in range(lo_c, hi_c):
            rim = static[r, c] and (
                (r > 0 and not static[r - 1, c])
                or (r + 1 < rows and not static[r + 1, c])
                or (c > 0 and not static[r, c - 1])
                or (c + 1 < cols and not static[r, c + 1])
            )
            if not (rim or held[r - lo_r, c - lo_c]) and not (
                grown[r - lo_r, c - lo_c] and not static[r, c] and evidence[r * cols + c] >= 0.0
            ):
                continue
            px = min(max(x, float(c)), c + 1.0)
            py = min(max(y, float(r)), r + 1.0)
            if math.hypot(px - x, py - y) <= reach:
                gx = px * res
                gy = py * res
                out[m, 0] = gx0 + rc * gx - rs * gy
                out[m, 1] = gy0 + rs * gx + rc * gy
                m += 1
    return out[:m].copy()
