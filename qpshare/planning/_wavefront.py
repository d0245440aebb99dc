"""Compiled wavefronts (numba): exact 8-connected Dijkstra and fast marching on a grid.

Both expand from the goal cells with a bucket queue, in cell units on C-contiguous arrays, and
know nothing of the world frame.  scipy's ``csgraph.dijkstra`` takes several seconds on a 2000 x
2000 grid (``qpshare bench navfn`` measures it), too slow for the navigation function's budget.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from qpshare.planning import _tiles

_SQRT2 = math.sqrt(2.0)
_CLEAN = 1
"""State of a passable cell none of whose neighbours fell since its last upwind update."""
_DIRTY = 3
"""State of a passable cell whose upwind update may give a new value (``_CLEAN`` | 2)."""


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
def _cost_range(
    passable: NDArray[np.bool_], cost: NDArray[np.float64], sources: NDArray[np.int64]
) -> tuple[float, float]:
    """The smallest and the largest cost among passable cells and sources."""
    flat_pas = passable.reshape(-1)
    flat_cost = cost.reshape(-1)
    lo = np.inf
    hi = 0.0
    for i in range(flat_pas.shape[0]):
        if flat_pas[i]:
            c = flat_cost[i]
            lo = min(lo, c)
            hi = max(hi, c)
    for i in range(sources.shape[0]):
        lo = min(lo, flat_cost[sources[i]])
        hi = max(hi, flat_cost[sources[i]])
    return lo, hi


@njit(cache=True, inline="always")
def upwind_value(a: float, b: float, f: float) -> float:
    """First-order upwind update of one cell from its best vertical and horizontal neighbours.

    Args:
        a: The smaller arrival time of the two vertical neighbours [m] (inf for none).
        b: The smaller arrival time of the two horizontal neighbours [m] (inf for none).
        f: The cell's cost times the cell size [m].

    Returns:
        The cell's arrival time [m].
    """
    if abs(a - b) < f:
        return 0.5 * (a + b + math.sqrt(2.0 * f * f - (a - b) * (a - b)))
    return min(a, b) + f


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

    A cell is updated again only when a neighbour has fallen below its value since its last
    update: the update is monotone in the neighbours, and a neighbour at or above the cell's value
    either is not the smaller one on its axis, or leaves the one-sided update of the other axis
    as it was, or makes the two-sided update at least that neighbour; every update it skips would
    have been rejected, so the values are those of updating every neighbour of every accepted
    cell, bit for bit, with about half the updates.

    Args:
        passable: Boolean array (rows, cols) of cells that may be entered.
        cost: Positive cost per cell length (rows, cols).
        dist: Array (rows, cols): the sources' values on entry, ``inf`` elsewhere; the arrival
            times on return.
        sources: Flat indices of the source cells.
    """
    if sources.shape[0] == 0:
        return
    rows, cols = passable.shape
    lo, hi = _cost_range(passable, cost, sources)
    # A uniform cost (no clearance term) is read from a register, not from a tiled copy.
    uniform = lo == hi
    per_row, band, bands = _tiles.layout(rows, cols)
    state = np.empty(bands * band, dtype=np.uint8)
    flat = np.empty(bands * band)
    cst = np.empty(1 if uniform else bands * band)
    for b in range(bands):
        _tiles.fill_band(b, passable, True, dist, cost, uniform, per_row, _DIRTY, state, flat, cst)
    _march(state, cst, flat, _tiles.indices(sources, cols, per_row), lo, hi, band)
    for r in range(rows):
        for c in range(cols):
            dist[r, c] = flat[_tiles.index(r + 1, c + 1, per_row)]


def eikonal_from_goal(
    blocked: NDArray[np.bool_],
    cost: NDArray[np.float64],
    goal_row: int,
    goal_col: int,
    lo: float,
    hi: float,
    scale: float,
) -> tuple[NDArray[np.float64], int, NDArray[np.float64], NDArray[np.bool_], float]:
    """:func:`eikonal` from one goal cell at 0 over the cells not blocked, for a full build.

    The same values bit for bit, without a passable mask, an input array or a pass for the
    cost range, and read out of the tiled arrays once, already scaled.  The passes before and
    after the march stay in one thread: they are light, and on a loaded machine waking the other
    thread for them costs more than it saves.  The large arrays come from numpy, which asks for
    huge pages (fewer page faults).

    Args:
        blocked: Boolean array (rows, cols) of cells that may not be entered; not the goal.
        cost: Positive cost per cell length (rows, cols).
        goal_row: Row of the goal cell.
        goal_col: Column of the goal cell.
        lo: The smallest cost of the cells not blocked.
        hi: The largest cost of the cells not blocked.
        scale: Factor of the scaled arrival times (the cell size [m], for metres).

    Returns:
        (arrival times [cells] in the tiled layout of :mod:`~qpshare.planning._tiles` with a
        border, ``inf`` where the goal cannot be reached and on the border; its tiles per row of
        tiles; ``scale`` times the arrival times (rows, cols); the reachable cells (rows, cols);
        the largest arrival time [cells], 0 when only the goal is reachable).
    """
    rows, cols = blocked.shape
    per_row, band, bands = _tiles.layout(rows, cols)
    state = np.empty(bands * band, dtype=np.uint8)
    flat = np.empty(bands * band)
    cst = np.empty(1 if lo == hi else bands * band)
    scaled = np.empty((rows, cols))
    reach = np.empty((rows, cols), dtype=np.bool_)
    top = _from_goal(
        blocked, cost, goal_row, goal_col, lo, hi, scale, state, flat, cst, scaled, reach
    )
    return flat, per_row, scaled, reach, top


@njit(cache=True)
def _from_goal(
    blocked: NDArray[np.bool_],
    cost: NDArray[np.float64],
    goal_row: int,
    goal_col: int,
    lo: float,
    hi: float,
    scale: float,
    state: NDArray[np.uint8],
    flat: NDArray[np.float64],
    cst: NDArray[np.float64],
    scaled: NDArray[np.float64],
    reach: NDArray[np.bool_],
) -> float:
    # :func:`eikonal_from_goal` into its arrays; returns the largest arrival time.
    rows, cols = blocked.shape
    uniform = lo == hi
    per_row, band, bands = _tiles.layout(rows, cols)
    no_values = np.empty((0, 0))
    for b in range(bands):
        _tiles.fill_band(
            b, blocked, False, no_values, cost, uniform, per_row, _DIRTY, state, flat, cst
        )
    goal = _tiles.index(goal_row + 1, goal_col + 1, per_row)
    flat[goal] = 0.0
    _march(state, cst, flat, np.array([goal], dtype=np.int64), lo, hi, band)
    top = 0.0
    for r in range(rows):
        top = max(top, _tiles.read_row(flat, per_row, scale, scaled, reach, r))
    return top


@njit(cache=True)
def _march(
    state: NDArray[np.uint8],
    cst: NDArray[np.float64],
    flat: NDArray[np.float64],
    src: NDArray[np.int64],
    lo: float,
    hi: float,
    band: int,
) -> None:
    # The marching of :func:`eikonal` on the tiled arrays (band: cells per row of tiles).
    uniform = lo == hi
    n = flat.shape[0]
    width = lo / _SQRT2
    inv_width = 1.0 / width
    buckets, count, mask = _new_queue(hi / width, n)
    cap = buckets.shape[1]
    fullest = 0
    order = src[np.argsort(flat[src])]
    si = 0
    k = int(flat[order[0]] * inv_width)
    while True:
        # fullest is 0 exactly when every bucket is empty: go to the next source, or stop.
        if fullest == 0:
            if si == order.shape[0]:
                break
            k = max(k, int(flat[order[si]] * inv_width))
        slot = k & mask
        buckets, si, _added = _enqueue_sources(buckets, count, slot, order, si, k, flat, inv_width)
        cap = buckets.shape[1]
        fullest = max(fullest, count[slot])
        i = 0
        while i < count[slot]:
            u = buckets[slot, i]
            i += 1
            if fullest + 4 > cap:
                buckets = _grow(buckets)
                cap = buckets.shape[1]
            for j in range(4):
                if j == 0:
                    w = _tiles.north(u, band)
                elif j == 1:
                    w = _tiles.west(u)
                elif j == 2:
                    w = _tiles.east(u)
                else:
                    w = _tiles.south(u, band)
                if state[w] != _DIRTY:
                    continue
                state[w] = _CLEAN
                up = _tiles.north(w, band)
                down = _tiles.south(w, band)
                left = _tiles.west(w)
                right = _tiles.east(w)
                north = flat[up]
                south = flat[down]
                west = flat[left]
                east = flat[right]
                a = min(north, south)
                b = min(west, east)
                t = upwind_value(a, b, lo if uniform else cst[w])
                if t < flat[w] - 1e-12 * (1.0 + t):
                    flat[w] = t
                    fullest = max(fullest, _push(buckets, count, mask, k, t * inv_width, w))
                    # A neighbour at or below t gives the same update as before, or one it
                    # rejects (see the docstring), so only the ones above t are made dirty
                    # (without branches: which ones are is hard to predict).
                    state[up] |= np.uint8(2 * (t < north))
                    state[down] |= np.uint8(2 * (t < south))
                    state[left] |= np.uint8(2 * (t < west))
                    state[right] |= np.uint8(2 * (t < east))
        count[slot] = 0
        fullest = count.max()
        k += 1
