"""Compiled exact Euclidean distance transforms (numba), the kernels behind grid inflation.

Felzenszwalb and Huttenlocher's two-pass lower-envelope transform, in cell units on C-contiguous
arrays: :func:`squared_edt` between cell centres, :func:`squared_box_edt` from every cell centre
to the nearest point of an occupied cell's square (the body of an obstacle as the world sees it).

The box distance is exact and separable: from the centre of cell (i, j) to the square of cell
(k, l) it is ``g(i - k) + g(j - l)`` with ``g(0) = 0`` and ``g(n) = (|n| - 1/2)²`` otherwise.  For
``l < j`` the term ``(j - 1/2 - l)²`` is a parabola rooted at l evaluated half a cell before j,
and for ``l > j`` the term ``(j + 1/2 - l)²`` one evaluated half a cell after it; each of these
evaluations over-estimates the terms of the other side, so the minimum of the lower envelope at
``j - 1/2`` and at ``j + 1/2`` and of the cell's own value is the exact minimum over l.

scipy's ``distance_transform_edt`` takes about 0.6 s on a 2000 x 2000 grid (``qpshare bench
navfn`` measures both), too slow for the navigation function's one-second budget.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange
from numpy.typing import NDArray

from qpshare.planning import _tiles


@njit(cache=True)
def _envelope(f: NDArray[np.float64], v: NDArray[np.int64], z: NDArray[np.float64]) -> int:
    # Felzenszwalb & Huttenlocher (2012): the lower envelope of the parabolas rooted at finite f;
    # v holds their roots, z the boundaries between them.  Returns the last index, -1 for none.
    return _envelope_between(f, 0, f.shape[0] - 1, v, z)


@njit(cache=True)
def _line(
    f: NDArray[np.float64],
    out: NDArray[np.float64],
    v: NDArray[np.int64],
    z: NDArray[np.float64],
    box: bool,
) -> None:
    # Centres: min over p of f[p] + (q - p)^2.  Boxes: min over p of f[p] + g(q - p) with
    # g(0) = 0, g(n) = (|n| - 1/2)^2, the envelope read at q -/+ 1/2 and f[q] itself.
    n = f.shape[0]
    if _envelope(f, v, z) < 0:
        for q in range(n):
            out[q] = np.inf
        return
    j = 0
    if not box:
        for q in range(n):
            while z[j + 1] < q:
                j += 1
            p = v[j]
            out[q] = (q - p) * (q - p) + f[p]
        return
    # The envelope at q + 1/2 is also the one at (q + 1) - 1/2: read once, used twice.
    x = -0.5
    while z[j + 1] < x:
        j += 1
    p = v[j]
    before = (x - p) * (x - p) + f[p]
    for q in range(n):
        x = q + 0.5
        while z[j + 1] < x:
            j += 1
        p = v[j]
        after = (x - p) * (x - p) + f[p]
        out[q] = min(before, after, f[q])
        before = after


_STRIP = 64
"""Columns one thread sweeps together in the first pass (rows are contiguous in memory)."""


@njit(cache=True)
def _column_strip(features: NDArray[np.bool_], near: NDArray[np.int32], s: int) -> None:
    # First pass for binary features, along the columns of strip s: the nearest feature's row in
    # every cell's column (-1 for none), the one above on a tie, as the lower envelope of
    # parabolas rooted at the features picks it.  Two sweeps over the rows, a strip of columns
    # at a time, read the grid in memory order instead of column by column.
    # Selects instead of branches, on row slices, so that the strip's columns go in vectors.
    rows, cols = features.shape
    c0 = s * _STRIP
    c1 = min(c0 + _STRIP, cols)
    width = c1 - c0
    last = np.full(width, -1, dtype=np.int32)
    for r in range(rows):
        here = features[r, c0:c1]
        out = near[r, c0:c1]
        for c in range(width):
            up = np.int32(r) if here[c] else last[c]
            last[c] = up
            out[c] = up
    last[:] = -1
    for r in range(rows - 1, -1, -1):
        here = features[r, c0:c1]
        out = near[r, c0:c1]
        for c in range(width):
            down = np.int32(r) if here[c] else last[c]
            last[c] = down
            up = out[c]
            out[c] = down if (up < 0) | ((down >= 0) & (down - r < r - up)) else up


@njit(cache=True, parallel=True)
def columns_into(features: NDArray[np.bool_], near: NDArray[np.int32]) -> None:
    """First pass: every cell's nearest feature row in its column, -1 for none; strips in parallel.

    Args:
        features: Boolean array (rows, cols).
        near: Array (rows, cols), written with the rows.
    """
    for s in prange((features.shape[1] + _STRIP - 1) // _STRIP):
        _column_strip(features, near, s)


@njit(cache=True)
def columns_serial_into(features: NDArray[np.bool_], near: NDArray[np.int32]) -> None:
    """:func:`columns_into` in one thread (for a window, waking the others costs more)."""
    for s in range((features.shape[1] + _STRIP - 1) // _STRIP):
        _column_strip(features, near, s)


@njit(cache=True)
def columns(features: NDArray[np.bool_]) -> NDArray[np.int32]:
    """:func:`columns_into` into a new array (rows, cols) of rows."""
    near = np.empty(features.shape, dtype=np.int32)
    columns_into(features, near)
    return near


@njit(cache=True)
def columns_serial(features: NDArray[np.bool_]) -> NDArray[np.int32]:
    """:func:`columns_serial_into` into a new array (rows, cols) of rows."""
    near = np.empty(features.shape, dtype=np.int32)
    columns_serial_into(features, near)
    return near


@njit(cache=True)
def _column_distance(near: NDArray[np.int32], r: int, c: int, box: bool) -> float:
    # The first pass's squared distance in a column: between centres, or to the nearest square
    # (g(n) = (|n| - 1/2)^2, 0 on the feature itself); inf without a feature.
    p = near[r, c]
    if p < 0:
        return math.inf
    d = abs(r - p)
    if not box:
        return float(d * d)
    if d == 0:
        return 0.0
    half: float = (d - 0.5) * (d - 0.5)
    return half


@njit(cache=True)
def squared_row(
    near: NDArray[np.int32], r: int, out: NDArray[np.float64], box: bool, cutoff: float
) -> None:
    """Second pass along row r from the first pass's nearest rows (:func:`columns`).

    With a finite ``cutoff``, the columns whose own squared distance exceeds it are left out of
    the envelope: a cell whose squared distance is at most the cutoff is reached by a feature
    no farther than that in its column, so it gets its exact value; any other gets a value
    above the cutoff (inf where no feature is left), never below its own.

    Args:
        near: The first pass's nearest feature row per cell (rows, cols), -1 for none.
        r: The row.
        out: Written with the row's squared distances (cols,) [cells²].
        box: To the nearest square rather than the nearest centre.
        cutoff: Squared distance beyond which values need not be exact [cells²]; inf for none.
    """
    cols = near.shape[1]
    f = np.empty(cols)
    for c in range(cols):
        d = _column_distance(near, r, c, box)
        f[c] = d if d <= cutoff else np.inf
    v = np.empty(cols, dtype=np.int64)
    z = np.empty(cols + 1)
    _line(f, out, v, z, box)


@njit(cache=True, parallel=True)
def _two_pass(features: NDArray[np.bool_], box: bool) -> NDArray[np.float64]:
    rows, cols = features.shape
    near = columns(features)
    out = np.empty((rows, cols))
    for r in prange(rows):
        squared_row(near, r, out[r], box, np.inf)
    return out


@njit(cache=True)
def _two_pass_serial(features: NDArray[np.bool_], box: bool) -> NDArray[np.float64]:
    # The same in one thread: for a window, waking the other threads costs more than the work.
    rows, cols = features.shape
    near = columns_serial(features)
    out = np.empty((rows, cols))
    for r in range(rows):
        squared_row(near, r, out[r], box, np.inf)
    return out


_SERIAL_CELLS = 1 << 20
"""Grids up to this many cells are transformed in one thread.  Waking the other thread costs
about 10 ms a parallel region on a loaded two-core machine (other processes, or the workers of a
study), more than the whole transform of a 1000 x 1000 grid takes in one thread."""


def squared_box_edt(features: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Exact squared distance from every cell centre to the nearest True cell's square [cells²].

    Args:
        features: Boolean array (rows, cols).

    Returns:
        Float array (rows, cols): 0 on True cells, ``inf`` everywhere when there is none.
    """
    kernel = _two_pass_serial if features.size <= _SERIAL_CELLS else _two_pass
    out: NDArray[np.float64] = kernel(features, True)
    return out


def squared_edt(features: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Exact squared Euclidean distance from every cell to the nearest True cell [cells²].

    Args:
        features: Boolean array (rows, cols).

    Returns:
        Float array (rows, cols); ``inf`` everywhere when there is no True cell.
    """
    kernel = _two_pass_serial if features.size <= _SERIAL_CELLS else _two_pass
    out: NDArray[np.float64] = kernel(features, False)
    return out


@njit(cache=True)
def _nearest_1d(
    f: NDArray[np.float64],
    out: NDArray[np.float64],
    arg: NDArray[np.int64],
    v: NDArray[np.int64],
    z: NDArray[np.float64],
) -> None:
    # The envelope of parabolas rooted at finite f, with the root each query point takes.
    n = f.shape[0]
    if _envelope(f, v, z) < 0:
        for q in range(n):
            out[q] = np.inf
            arg[q] = -1
        return
    j = 0
    for q in range(n):
        while z[j + 1] < q:
            j += 1
        p = v[j]
        out[q] = (q - p) * (q - p) + f[p]
        arg[q] = p


@njit(cache=True, parallel=True)
def nearest_feature(features: NDArray[np.bool_]) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Exact squared distance between cell centres to the nearest True cell, and that cell.

    Args:
        features: Boolean array (rows, cols) with at least one True cell.

    Returns:
        (squared distance [cells²], flat index of the nearest True cell), both (rows, cols).
    """
    rows, cols = features.shape
    near = columns(features)
    out = np.empty((rows, cols))
    index = np.empty((rows, cols), dtype=np.int64)
    for r in prange(rows):
        f = np.empty(cols)
        for c in range(cols):
            f[c] = _column_distance(near, r, c, False)
        v = np.empty(cols, dtype=np.int64)
        z = np.empty(cols + 1)
        col = np.empty(cols, dtype=np.int64)
        _nearest_1d(f, out[r], col, v, z)
        for c in range(cols):
            p = col[c]
            index[r, c] = near[r, p] * cols + p if p >= 0 else -1
    return out, index


@njit(cache=True)
def _envelope_between(
    f: NDArray[np.float64], lo: int, hi: int, v: NDArray[np.int64], z: NDArray[np.float64]
) -> int:
    # :func:`_envelope` of the parabolas rooted at lo..hi (inclusive), indices kept absolute so
    # that every intersection is computed as over the whole line.
    # The intersection with the parabola that stays on top is the new boundary: one division
    # per parabola removed or kept, not two.
    k = -1
    for q in range(lo, hi + 1):
        if not math.isfinite(f[q]):
            continue
        fq = f[q] + q * q
        s = -np.inf
        while k >= 0:
            p = v[k]
            s = (fq - (f[p] + p * p)) / (2.0 * (q - p))
            if s > z[k]:
                break
            k -= 1
        if k < 0:
            s = -np.inf
        k += 1
        v[k] = q
        z[k] = s
        z[k + 1] = np.inf
    return k


@njit(cache=True)
def _extend_row(
    features: NDArray[np.bool_],
    near: NDArray[np.int32],
    values: NDArray[np.float64],
    per_row: int,
    out: NDArray[np.float64],
    penalty: float,
    scale: float,
    r: int,
) -> None:
    # Row r of :func:`extend_into`, run by run: values read at the True cells, out written at
    # the others.
    cols = features.shape[1]
    start = 0
    f = np.empty(0)
    v = np.empty(0, dtype=np.int64)
    z = np.empty(0)
    while start < cols:
        if features[r, start]:
            start += 1
            continue
        if f.shape[0] == 0:
            f = np.empty(cols)
            v = np.empty(cols, dtype=np.int64)
            z = np.empty(cols + 1)
        end = start
        while end < cols and not features[r, end]:
            end += 1
        lo = max(start - 1, 0)
        hi = min(end, cols - 1)
        for c in range(lo, hi + 1):
            f[c] = _column_distance(near, r, c, False)
        top = _envelope_between(f, lo, hi, v, z)
        j = 0
        for c in range(start, end):
            while j < top and z[j + 1] < c:
                j += 1
            p = v[j]
            q = near[r, p]
            if per_row > 0:
                reached = values[_tiles.index(q + 1, p + 1, per_row)]
            else:
                reached = values[q * cols + p]
            out[r, c] = (reached + penalty * math.sqrt((c - p) * (c - p) + f[p])) * scale
        start = end


@njit(cache=True, parallel=True)
def _extend_parallel(
    features: NDArray[np.bool_],
    near: NDArray[np.int32],
    values: NDArray[np.float64],
    per_row: int,
    out: NDArray[np.float64],
    penalty: float,
    scale: float,
) -> None:
    for r in prange(features.shape[0]):
        _extend_row(features, near, values, per_row, out, penalty, scale, r)


@njit(cache=True)
def _extend_serial(
    features: NDArray[np.bool_],
    near: NDArray[np.int32],
    values: NDArray[np.float64],
    per_row: int,
    out: NDArray[np.float64],
    penalty: float,
    scale: float,
) -> None:
    for r in range(features.shape[0]):
        _extend_row(features, near, values, per_row, out, penalty, scale, r)


def extend_from_nearest(
    features: NDArray[np.bool_], values: NDArray[np.float64], penalty: float
) -> None:
    """Give every other cell its nearest True cell's value plus ``penalty`` per cell, in place.

    The same as ``values[~f] = values.flat[i[~f]] + penalty * sqrt(sq[~f])`` with ``sq, i`` from
    :func:`nearest_feature`, bit for bit, without its two full-size arrays.  Along a row, a run
    of other cells is bounded by True cells (at distance 0), whose parabolas lie below every
    parabola beyond them over the run and are never removed from the lower envelope, so the
    envelope over the run and its two bounds alone picks the same cell at the same distance.

    Args:
        features: Boolean array (rows, cols) with at least one True cell.
        values: C-contiguous array (rows, cols), read at the True cells and written at the
            others.
        penalty: Value per cell of distance to the nearest True cell.
    """
    extend_into(features, values.reshape(-1), 0, values, penalty, 1.0)


def extend_into(
    features: NDArray[np.bool_],
    values: NDArray[np.float64],
    per_row: int,
    out: NDArray[np.float64],
    penalty: float,
    scale: float,
) -> None:
    """:func:`extend_from_nearest` of values in a flat layout, times ``scale``, into ``out``.

    Only the cells that are not True are written, each with ``scale`` times what
    :func:`extend_from_nearest` would leave in it (the same operations, so the same bits as
    extending and then scaling); the True cells of ``out`` are left as they are.

    Args:
        features: Boolean array (rows, cols) with at least one True cell.
        values: The values, read at the True cells: the tiled layout of
            :mod:`~qpshare.planning._tiles` of the grid with its border when ``per_row`` is
            positive, else the grid's cells in row-major order.
        per_row: Tiles per row of tiles of ``values``, or 0 for row-major.
        out: Array (rows, cols), written at the cells that are not True.
        penalty: Value per cell of distance to the nearest True cell.
        scale: Factor applied to every result.
    """
    if features.all():
        return
    # The large arrays come from numpy, which asks for huge pages (fewer page faults).
    near = np.empty(features.shape, dtype=np.int32)
    if features.size <= _SERIAL_CELLS:
        columns_serial_into(features, near)
        _extend_serial(features, near, values, per_row, out, penalty, scale)
    else:
        columns_into(features, near)
        _extend_parallel(features, near, values, per_row, out, penalty, scale)
