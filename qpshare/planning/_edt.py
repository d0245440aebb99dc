"""Compiled exact Euclidean distance transform (numba), the kernel behind grid inflation.

Felzenszwalb and Huttenlocher's two-pass lower-envelope transform, in cell units on C-contiguous
arrays.  scipy's ``distance_transform_edt`` takes about 0.6 s on a 2000 x 2000 grid (``qpshare
bench navfn`` measures both), too slow for the navigation function's one-second budget.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange
from numpy.typing import NDArray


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
