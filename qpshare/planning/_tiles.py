"""The tiled memory layout of fast marching (numba): a grid with a border, in square tiles.

A wavefront sweeps the grid as a ring.  In row-major order, where the ring runs along a column
every cell of it is in a cache line and a page of its own, and the ring of a 2000 x 2000 grid no
longer stays in the cache from one pass to the next.  Here the grid, with a border of one cell
on every side, is cut into tiles of ``TILE`` x ``TILE`` cells, each contiguous in memory and
row-major inside, the tiles themselves row-major: a ring crossing a tile touches a few kilobytes
whichever way it runs.  The last row and column of tiles reach beyond the border; those cells
are border cells too.  Indices of neighbours cost a compare, not a multiplication.
"""

from __future__ import annotations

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
