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


@njit(cache=True)
def _envelope(f: NDArray[np.float64], v: NDArray[np.int64], z: NDArray[np.float64]) -> int:
    # Felzenszwalb & Huttenlocher (2012): the lower envelope of the parabolas rooted at finite f;
    # v holds their roots, z the boundaries between them.  Returns the last index, -1 for none.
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
    return k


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
    for q in range(n):
        if not box:
            while z[j + 1] < q:
                j += 1
            p = v[j]
            out[q] = (q - p) * (q - p) + f[p]
            continue
        x = q - 0.5
        while z[j + 1] < x:
            j += 1
        p = v[j]
        best = (x - p) * (x - p) + f[p]
        x = q + 0.5
        while z[j + 1] < x:
            j += 1
        p = v[j]
        best = min(best, (x - p) * (x - p) + f[p], f[q])
        out[q] = best


@njit(cache=True, parallel=True)
def _two_pass(features: NDArray[np.bool_], box: bool) -> NDArray[np.float64]:
    rows, cols = features.shape
    first = np.empty((cols, rows))
    for c in prange(cols):
        f = np.empty(rows)
        v = np.empty(rows, dtype=np.int64)
        z = np.empty(rows + 1)
        for r in range(rows):
            f[r] = 0.0 if features[r, c] else np.inf
        _line(f, first[c], v, z, box)
    across = np.ascontiguousarray(first.T)
    out = np.empty((rows, cols))
    for r in prange(rows):
        v = np.empty(cols, dtype=np.int64)
        z = np.empty(cols + 1)
        _line(across[r], out[r], v, z, box)
    return out


def squared_box_edt(features: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Exact squared distance from every cell centre to the nearest True cell's square [cells²].

    Args:
        features: Boolean array (rows, cols).

    Returns:
        Float array (rows, cols): 0 on True cells, ``inf`` everywhere when there is none.
    """
    out: NDArray[np.float64] = _two_pass(features, True)
    return out


def squared_edt(features: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Exact squared Euclidean distance from every cell to the nearest True cell [cells²].

    Args:
        features: Boolean array (rows, cols).

    Returns:
        Float array (rows, cols); ``inf`` everywhere when there is no True cell.
    """
    out: NDArray[np.float64] = _two_pass(features, False)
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
    first = np.empty((cols, rows))
    row_of = np.empty((cols, rows), dtype=np.int64)
    for c in prange(cols):
        f = np.empty(rows)
        v = np.empty(rows, dtype=np.int64)
        z = np.empty(rows + 1)
        for r in range(rows):
            f[r] = 0.0 if features[r, c] else np.inf
        _nearest_1d(f, first[c], row_of[c], v, z)
    across = np.ascontiguousarray(first.T)
    rows_t = np.ascontiguousarray(row_of.T)
    out = np.empty((rows, cols))
    index = np.empty((rows, cols), dtype=np.int64)
    for r in prange(rows):
        v = np.empty(cols, dtype=np.int64)
        z = np.empty(cols + 1)
        col = np.empty(cols, dtype=np.int64)
        _nearest_1d(across[r], out[r], col, v, z)
        for c in range(cols):
            p = col[c]
            index[r, c] = rows_t[r, p] * cols + p if p >= 0 else -1
    return out, index
