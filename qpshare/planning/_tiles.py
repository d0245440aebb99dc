"""The tiled memory layout of fast marching (numba): a grid with a border, in square tiles.

A wavefront sweeps the grid as a ring.  In row-major order, where the ring runs along a column
every cell of it is in a cache line and a page of its own, and the ring of a 2000 x 2000 grid no
longer stays in the cache from one pass to the next.  Here the grid, with a border of one cell
on every side, is cut into tiles of ``TILE`` x ``TILE`` cells, each contiguous in memory and
row-major inside, the tiles themselves row-major: a ring crossing a tile touches a few kilobytes
whichever way it runs.  The last row and column of tiles reach beyond the border; those cells
are border cells too.  Indices of neighbours cost a compare, not a multiplication.  The arrays
are filled from the grid and read back into it row by row (:func:`fill_band`, :func:`read_row`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

TILE_BITS = 4
"""log2 of the side of a tile [cells]."""
TILE = 1 << TILE_BITS
"""Side of a tile [cells]: 16, so a tile of float64 values is 2 KiB."""
TILE_CELLS = TILE * TILE
"""Cells in a tile."""
_COL = TILE - 1
"""Bits of a cell's column inside its tile."""
_ROW = _COL << TILE_BITS
"""Bits of a cell's row inside its tile."""


@njit(cache=True)
def layout(rows: int, cols: int) -> tuple[int, int, int]:
    """Tiles of a grid of ``rows`` x ``cols`` cells with its border.

    Args:
        rows: Rows of the grid, without the border.
        cols: Columns of the grid, without the border.

    Returns:
        (tiles per row of tiles, cells per row of tiles, rows of tiles).
    """
    per_row = (cols + 2 + _COL) >> TILE_BITS
    return per_row, per_row * TILE_CELLS, (rows + 2 + _COL) >> TILE_BITS


@njit(cache=True, inline="always")
def index(r: int, c: int, per_row: int) -> int:
    """Index of the cell in row r and column c of the grid with its border (0 is the border)."""
    tile = (r >> TILE_BITS) * per_row + (c >> TILE_BITS)
    return (tile << (2 * TILE_BITS)) | ((r & _COL) << TILE_BITS) | (c & _COL)


@njit(cache=True, inline="always")
def north(i: int, band: int) -> int:
    """The cell above cell i; ``band`` is the number of cells in a row of tiles."""
    return i - TILE if (i & _ROW) != 0 else i - band + _ROW


@njit(cache=True, inline="always")
def south(i: int, band: int) -> int:
    """The cell below cell i."""
    return i + TILE if (i & _ROW) != _ROW else i + band - _ROW


@njit(cache=True, inline="always")
def west(i: int) -> int:
    """The cell left of cell i."""
    return i - 1 if (i & _COL) != 0 else i - TILE_CELLS + _COL


@njit(cache=True, inline="always")
def east(i: int) -> int:
    """The cell right of cell i."""
    return i + 1 if (i & _COL) != _COL else i + TILE_CELLS - _COL


@njit(cache=True)
def indices(flat: NDArray[np.int64], cols: int, per_row: int) -> NDArray[np.int64]:
    """Tiled indices of cells given by their flat index in the grid without its border."""
    out = np.empty(flat.shape[0], dtype=np.int64)
    for i in range(flat.shape[0]):
        r = flat[i] // cols
        out[i] = index(r + 1, flat[i] - r * cols + 1, per_row)
    return out


@njit(cache=True)
def fill_band(
    b: int,
    mask: NDArray[np.bool_],
    free_when: bool,
    values: NDArray[np.float64],
    cost: NDArray[np.float64],
    uniform: bool,
    per_row: int,
    free_state: int,
    state: NDArray[np.uint8],
    flat: NDArray[np.float64],
    cst: NDArray[np.float64],
) -> None:
    """Row of tiles b of fast marching's arrays from a grid.

    A cell's state is 0 when it may not be entered (the border, and the cells whose ``mask`` is
    not ``free_when``), else ``free_state``.  Its value is from ``values`` when that has the grid's
    shape, else inf; its cost is written only when the cost is not uniform.
    """
    rows, cols = mask.shape
    band = per_row * TILE_CELLS
    with_values = values.shape == mask.shape
    for i in range(b * band, (b + 1) * band):
        state[i] = 0
        flat[i] = np.inf
        if not uniform:
            cst[i] = 1.0
    for r in range(max(b * TILE, 1), min((b + 1) * TILE, rows + 1)):
        for c in range(1, cols + 1):
            i = index(r, c, per_row)
            state[i] = free_state if mask[r - 1, c - 1] == free_when else 0
            if with_values:
                flat[i] = values[r - 1, c - 1]
            if not uniform:
                cst[i] = cost[r - 1, c - 1]


@njit(cache=True)
def read_row(
    flat: NDArray[np.float64],
    per_row: int,
    scale: float,
    out: NDArray[np.float64],
    reach: NDArray[np.bool_],
    r: int,
) -> float:
    """Row r of the grid (without its border) from tiled values: scaled, and which are finite.

    Args:
        flat: Tiled values.
        per_row: Tiles per row of tiles.
        scale: Factor applied to every value written to ``out``.
        out: Written in row r with ``scale`` times the values (rows, cols).
        reach: Written in row r with whether the values are finite (rows, cols).
        r: The row.

    Returns:
        The row's largest finite value, unscaled (0 for none).
    """
    top = 0.0
    row = out[r]
    ok_row = reach[r]
    for c in range(reach.shape[1]):
        t = flat[index(r + 1, c + 1, per_row)]
        row[c] = t * scale
        ok = math.isfinite(t)
        ok_row[c] = ok
        if ok and t > top:
            top = t
    return top
