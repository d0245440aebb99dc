"""The fused kernels of a full build give the bits of the plain steps they replace.

A full build fuses the distance transform with the geometry, fills fast marching's tiled arrays
in parallel and writes φ in metres from the tiled arrival times; each is checked here against
the unfused composition (which is itself checked against brute force and scipy elsewhere), on
grids above and below the size at which the kernels go parallel.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from qpshare.planning import _cost, _edt, _tiles, _wavefront
from qpshare.reference import bucket_fast_marching

SHAPES = [(1, 1), (7, 40), (33, 17), (64, 64), (300, 260), (1030, 1020)]
"""Shapes on both sides of tile multiples and of the parallel threshold (2^20 cells)."""


def _occupied(shape: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    occ = rng.random(shape) < rng.uniform(0.005, 0.2)
    out: np.ndarray = ndimage.binary_dilation(occ, iterations=int(rng.integers(0, 3)))
    return out


@pytest.mark.parametrize("shape", SHAPES)
def test_geometry_of_occupied_is_the_geometry_of_the_transform(shape: tuple[int, int]) -> None:
    rng = np.random.default_rng(sum(shape))
    for weight, reach in ((0.0, 1.0), (2.0, 0.3)):
        occ = _occupied(shape, rng)
        full = _edt.squared_box_edt(occ)
        args = (0.05, 0.1 + 5e-11, 0.1, weight, reach)
        _, b_ref, c_ref = _cost.geometry(full.copy(), *args)
        b, c, lo, hi = _cost.geometry_of_occupied(occ, *args)
        np.testing.assert_array_equal(b, b_ref)
        np.testing.assert_array_equal(c, c_ref)
        free = ~b_ref
        assert lo == (c_ref[free].min() if free.any() else np.inf)
        assert hi == (c_ref[free].max() if free.any() else 0.0)
        rows, cols = shape
        r0, c0 = int(rng.integers(0, rows)), int(rng.integers(0, cols))
        r1, c1 = int(rng.integers(r0 + 1, rows + 1)), int(rng.integers(c0 + 1, cols + 1))
        b_w, c_w, _, _ = _cost.geometry_of_occupied(occ, *args, (r0, r1, c0, c1))
        np.testing.assert_array_equal(b_w, b_ref[r0:r1, c0:c1])
        np.testing.assert_array_equal(c_w, c_ref[r0:r1, c0:c1])


@pytest.mark.parametrize("shape", SHAPES)
def test_marching_from_the_goal_is_fast_marching_from_it(shape: tuple[int, int]) -> None:
    rng = np.random.default_rng(3 * sum(shape))
    for weighted in (False, True):
        blocked = _occupied(shape, rng)
        if blocked.all():
            continue
        cost = 1.0 + 2.0 * rng.random(shape) if weighted else np.ones(shape)
        free = np.argwhere(~blocked)
        gr, gc = (int(x) for x in free[rng.integers(len(free))])
        ref = np.full(shape, np.inf)
        ref[gr, gc] = 0.0
        source = np.array([gr * shape[1] + gc], dtype=np.int64)
        if shape[0] * shape[1] <= 4096:
            expected = bucket_fast_marching(~blocked, cost, ref.copy())
        else:
            expected = None
        _wavefront.eikonal(~blocked, cost, ref, source)
        if expected is not None:
            np.testing.assert_array_equal(ref, expected)
        lo, hi = float(cost[~blocked].min()), float(cost[~blocked].max())
        flat, per_row, scaled, reach, top = _wavefront.eikonal_from_goal(
            blocked, cost, gr, gc, lo, hi, 0.05
        )
        np.testing.assert_array_equal(_untiled(flat, per_row, shape), ref)
        np.testing.assert_array_equal(scaled, ref * 0.05)
        np.testing.assert_array_equal(reach, np.isfinite(ref))
        assert top == ref[np.isfinite(ref)].max()


def _untiled(flat: np.ndarray, per_row: int, shape: tuple[int, int]) -> np.ndarray:
    # The grid of tiled values, border included (rows + 2, cols + 2), cell by cell.
    rows, cols = shape
    out = np.empty((rows + 2, cols + 2))
    for r in range(rows + 2):
        for c in range(cols + 2):
            out[r, c] = flat[_tiles.index(r, c, per_row)]
    assert np.all(np.isinf(out[[0, -1], :])) and np.all(np.isinf(out[:, [0, -1]]))
    return out[1:-1, 1:-1]


def _tiled(values: np.ndarray) -> tuple[np.ndarray, int]:
    # Values in the tiled layout with a border of inf, cell by cell.
    rows, cols = values.shape
    per_row, band, bands = _tiles.layout(rows, cols)
    flat = np.full(bands * band, np.inf)
    for r in range(rows):
        for c in range(cols):
            flat[_tiles.index(r + 1, c + 1, per_row)] = values[r, c]
    return flat, per_row


@pytest.mark.parametrize("shape", SHAPES)
def test_scaled_extension_is_the_extension_then_the_scale(shape: tuple[int, int]) -> None:
    rng = np.random.default_rng(5 * sum(shape))
    for density in (0.02, 0.5, 1.0):
        features = rng.random(shape) < density
        if not features.any():
            features[rng.integers(shape[0]), rng.integers(shape[1])] = True
        values = rng.uniform(0.0, 50.0, shape)
        expected = values.copy()
        _edt.extend_from_nearest(features, expected, 7.25)
        expected *= 0.05
        out = values * 0.05
        _edt.extend_into(features, values.reshape(-1), 0, out, 7.25, 0.05)
        np.testing.assert_array_equal(out, expected)
        if values.size <= 300 * 260:
            flat, per_row = _tiled(values)
            out = values * 0.05
            _edt.extend_into(features, flat, per_row, out, 7.25, 0.05)
            np.testing.assert_array_equal(out, expected)


def test_tile_neighbours_are_the_grid_neighbours() -> None:
    rows, cols = 37, 50
    per_row, band, bands = _tiles.layout(rows, cols)
    assert bands * _tiles.TILE >= rows + 2 and per_row * _tiles.TILE >= cols + 2
    seen = set()
    for r in range(1, rows + 1):
        for c in range(1, cols + 1):
            i = _tiles.index(r, c, per_row)
            assert 0 <= i < bands * band
            seen.add(i)
            assert _tiles.north(i, band) == _tiles.index(r - 1, c, per_row)
            assert _tiles.south(i, band) == _tiles.index(r + 1, c, per_row)
            assert _tiles.west(i) == _tiles.index(r, c - 1, per_row)
            assert _tiles.east(i) == _tiles.index(r, c + 1, per_row)
    assert len(seen) == rows * cols
