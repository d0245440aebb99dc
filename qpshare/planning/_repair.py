"""Repair of a fast-marching field after occupied cells change, with compiled kernels (numba).

:func:`repair` recomputes the planner geometry in a window around the changes and repairs the
values in two steps, first the cells that got blocked or dearer, then those that got unblocked
or cheaper.  Blocking cells only raises arrival times, and only of the cells whose value was
computed, through the upwind updates, from a blocked cell.  :func:`shadow` finds them: a cell
depends on its smaller neighbour along an axis when the upwind update used that axis (always for
the smaller of the two axes, for both when they differ by less than the cell's cost).  Their
values are then recomputed by marching from the unchanged cells around them
(:func:`~qpshare.planning._wavefront.eikonal` on a window, :func:`march`), which gives the values
a full rebuild gives, in time proportional to the shadow rather than the map; :func:`penalise`
gives the cells that lost the goal their off-plan values.  Unblocking cells or lowering their
cost only lowers arrival times, and the old values bound the new ones from above: :func:`lower`
propagates the decrease from the changed cells alone, in time proportional to the cells whose
value falls.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

from qpshare.errors import GoalError
from qpshare.planning import _cost, _wavefront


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


@njit(cache=True, inline="always")
def _upwind(
    flat: NDArray[np.float64],
    reach: NDArray[np.bool_],
    f: float,
    i: int,
    r: int,
    c: int,
    rows: int,
    cols: int,
) -> float:
    # The first-order upwind update of fast marching (see _wavefront.eikonal) of flat cell i at
    # (r, c) from the reachable neighbours' values.
    a = np.inf
    if r > 0 and reach[i - cols]:
        a = flat[i - cols]
    if r < rows - 1 and reach[i + cols]:
        a = min(a, flat[i + cols])
    b = np.inf
    if c > 0 and reach[i - 1]:
        b = flat[i - 1]
    if c < cols - 1 and reach[i + 1]:
        b = min(b, flat[i + 1])
    return _wavefront.upwind_value(a, b, f)


@njit(cache=True)
def lower(
    t: NDArray[np.float64],
    reach: NDArray[np.bool_],
    blocked: NDArray[np.bool_],
    cost: NDArray[np.float64],
    seeds: NDArray[np.int64],
    unit: float,
    lo: float,
    hi: float,
) -> tuple[int, float]:
    """Lower arrival times after cells got cheaper or were unblocked, in place.

    ``t`` on the reachable cells must be the fast-marching fixed point for the costs before the
    change, which bound the new fixed point from above; only the seeds' own updates can differ.
    The seeds are updated from their neighbours, and every value that falls (by more than 1e-12
    relative, as fast marching accepts) is filed in a bucket queue as fast marching's
    (:func:`~qpshare.planning._wavefront.eikonal`, buckets ``lo * unit / sqrt(2)`` wide) and
    updates the passable neighbours above it, a cell being filed again when its value falls
    again.  An update only uses neighbours below its result and exceeds them by at least a
    bucket, so the result is the fixed point of the upwind scheme on the new costs, as a rebuild
    gives, in time proportional to the cells whose value fell.

    Args:
        t: Arrival times (rows, cols) in the unit of ``cost * unit``, lowered in place; only the
            reachable cells' values are read.
        reach: Reachable cells (rows, cols); cells that get a value become reachable.
        blocked: Cells that may not be entered (rows, cols), after the change.
        cost: Cost per cell (rows, cols), after the change.
        seeds: Flat indices of the cells that got cheaper or were unblocked.
        unit: Length of a cell in the unit of ``t``.
        lo: A lower bound of the cost of the passable cells (positive).
        hi: An upper bound of it.

    Returns:
        (how many times a value fell, the largest value that fell; 0 for none).
    """
    rows, cols = t.shape
    flat = t.reshape(rows * cols)
    known = reach.reshape(rows * cols)
    wall = blocked.reshape(rows * cols)
    fcost = cost.reshape(rows * cols)
    order = np.empty(seeds.shape[0], dtype=np.int64)
    m = 0
    fell = 0
    top = 0.0
    for s in seeds:
        r = s // cols
        c = s - r * cols
        if wall[s]:
            continue
        new = _upwind(flat, known, fcost[s] * unit, s, r, c, rows, cols)
        if new < (flat[s] if known[s] else np.inf) - 1e-12 * (1.0 + new):
            flat[s] = new
            known[s] = True
            order[m] = s
            m += 1
            fell += 1
            top = max(top, new)
    if m == 0:
        return 0, 0.0
    order = order[:m][np.argsort(flat[order[:m]])]
    width = lo * unit / math.sqrt(2.0)
    inv_width = 1.0 / width
    buckets, count, mask = _wavefront._new_queue(hi * unit / width, 4 * m)
    cap = buckets.shape[1]
    fullest = 0
    dr = (-1, 1, 0, 0)
    dc = (0, 0, -1, 1)
    pending = 0
    si = 0
    k = int(flat[order[0]] * inv_width)
    while pending > 0 or si < m:
        if pending == 0:
            k = max(k, int(flat[order[si]] * inv_width))
        slot = k & mask
        buckets, si, added = _wavefront._enqueue_sources(
            buckets, count, slot, order, si, k, flat, inv_width
        )
        cap = buckets.shape[1]
        fullest = max(fullest, count[slot])
        pending += added
        i = 0
        while i < count[slot]:
            u = buckets[slot, i]
            i += 1
            pending -= 1
            if fullest + 4 > cap:
                buckets = _wavefront._grow(buckets)
                cap = buckets.shape[1]
            ur = u // cols
            uc = u - ur * cols
            tu = flat[u]
            for j in range(4):
                r = ur + dr[j]
                c = uc + dc[j]
                if r < 0 or r >= rows or c < 0 or c >= cols:
                    continue
                w = r * cols + c
                if wall[w]:
                    continue
                old = flat[w] if known[w] else np.inf
                if old <= tu:
                    continue  # its update cannot use u
                new = _upwind(flat, known, fcost[w] * unit, w, r, c, rows, cols)
                if new < old - 1e-12 * (1.0 + new):
                    flat[w] = new
                    known[w] = True
                    size = _wavefront._push(buckets, count, mask, k, new * inv_width, w)
                    fullest = max(fullest, size)
                    pending += 1
                    fell += 1
                    top = max(top, new)
        count[slot] = 0
        fullest = count.max()
        k += 1
    return fell, top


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


class Repaired(NamedTuple):
    """The arrays of a navigation function after :func:`repair` (φ in metres)."""

    blocked: NDArray[np.bool_]
    cost: NDArray[np.float64]
    values: NDArray[np.float64]
    reachable: NDArray[np.bool_]
    top: float


def repair(
    old: NDArray[np.bool_],
    new: NDArray[np.bool_],
    field: Repaired,
    goal: tuple[int, int],
    resolution: float,
    grow: float,
    weight: float,
    fade: float,
) -> Repaired:
    """A navigation function's arrays after its occupied cells changed from ``old`` to ``new``.

    A cell whose distance to the squares can change lies within ``grow + fade`` (the reach of
    the cost, plus two cells) of a changed cell, and the squares that set its distance, where
    that matters, within as much of it: the blocked cells and the cost are recomputed from the
    squares of the window around the changes widened twice by that reach, bit for bit what a
    rebuild gives.  Then the values are repaired in two
    steps through a grid between the two: first only the cells made blocked or dearer change
    (their upwind shadow is marched again and the cells that lost the goal get the off-plan
    penalty), then the cells unblocked or made cheaper (:func:`lower`).  The first only raises
    values, the second only lowers them.

    Args:
        old: The occupied cells the field was computed for (rows, cols).
        new: The occupied cells now (rows, cols); must differ from ``old``.
        field: The field's arrays; none is changed (new ones are returned).
        goal: The goal cell (row, col).
        resolution: Cell size [m].
        grow: Radius the obstacles are grown by [m].
        weight: Clearance cost weight; 0 for none.
        fade: Clearance at which the cost vanishes [m] (1 when ``weight`` is 0).

    Returns:
        The repaired arrays.

    Raises:
        GoalError: The goal cell is blocked now.
    """
    rows, cols = old.shape
    rr, cc = np.nonzero(old != new)
    k = int(math.ceil((grow + (fade if weight > 0.0 else 0.0)) / resolution)) + 2
    r0, r1 = max(int(rr.min()) - k, 0), min(int(rr.max()) + k + 1, rows)
    c0, c1 = max(int(cc.min()) - k, 0), min(int(cc.max()) + k + 1, cols)
    o0, o1 = max(r0 - k, 0), min(r1 + k, rows)
    p0, p1 = max(c0 - k, 0), min(c1 + k, cols)
    b_w, c_w, _lo, _hi = _cost.geometry_of_occupied(
        np.ascontiguousarray(new[o0:o1, p0:p1]),
        resolution,
        grow + 1e-9 * resolution,
        grow,
        weight,
        fade,
        (r0 - o0, r1 - o0, c0 - p0, c1 - p0),
    )
    blocked = field.blocked.copy()
    cost = field.cost.copy() if weight > 0.0 else field.cost
    was_b = blocked[r0:r1, c0:c1]
    was_c = cost[r0:r1, c0:c1]
    free = ~b_w
    dearer = (b_w & ~was_b) | (free & (c_w > was_c))
    cheaper = free & (was_b | (c_w < was_c))
    gr, gc = goal[0] - r0, goal[1] - c0
    if 0 <= gr < r1 - r0 and 0 <= gc < c1 - c0 and b_w[gr, gc]:
        raise GoalError("the goal cell is blocked by the new obstacles")
    w = c1 - c0
    goal_index = goal[0] * cols + goal[1]  # 0 whatever its cost
    t = field.values.copy()
    reach = field.reachable.copy()
    top = field.top

    # The grid between: new blocked cells and dearer costs only; values only rise.
    was_b |= b_w
    if weight > 0.0:
        was_c[dearer] = c_w[dearer]
    seeds = np.flatnonzero(dearer)
    seeds = (seeds // w + r0) * cols + (seeds % w + c0)
    flat_t = t.reshape(-1)
    flat_reach = reach.reshape(-1)
    seeds = seeds[flat_reach[seeds] & (seeds != goal_index)].astype(np.int64)
    if len(seeds):
        redo = np.concatenate([seeds, shadow(t, reach, cost, seeds, resolution)])
        flat_reach[redo] = False
        flat_t[redo] = np.inf
        march(t, reach, blocked, cost, redo, resolution)
        done = np.isfinite(flat_t[redo])
        lost = redo[~done]
        flat_reach[redo] = done
        top = max(top, float(flat_t[redo[done]].max(initial=0.0)))
        if len(lost):
            penalise(t, lost, top + resolution)

    # The new grid: unblocked cells and cheaper costs; values only fall.
    was_b[:] = b_w
    if weight > 0.0:
        was_c[:] = c_w
    seeds = np.flatnonzero(cheaper)
    if len(seeds):
        seeds = ((seeds // w + r0) * cols + (seeds % w + c0)).astype(np.int64)
        _fell, low_top = lower(t, reach, blocked, cost, seeds, resolution, 1.0, 1.0 + weight)
        top = max(top, low_top)
    return Repaired(blocked, cost, t, reach, top)
