"""The navigation function's fast paths against independent computations.

Fast marching skips the updates no fallen neighbour can change, and the off-plan penalty builds
its envelopes over runs only: both must give the bits of the plain algorithms.  The repair after
new obstacles, with and without the clearance cost, must give what a rebuild on the changed grid
gives (see :meth:`NavigationFunction.with_obstacles` for the tolerance on the plan).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from qpshare import GoalError, NavigationFunction, OccupancyGrid, load_map
from qpshare.planning import _edt, _wavefront
from qpshare.planning.builtin_maps import BUILTIN_MAPS, builtin_map
from qpshare.planning.navigation import DEFAULT_MARGIN
from qpshare.reference import bucket_fast_marching

CLEARANCE = (2.0, 0.8)  # clearance weight, clearance distance [m]
SHORT_REACH = (0.7, 0.3)
PLAIN = (0.0, 1.0)


def _nav(
    grid: OccupancyGrid, goal: np.ndarray, radius: float, kw: tuple[float, float]
) -> NavigationFunction:
    return NavigationFunction(
        grid,
        goal,
        robot_radius=radius,
        margin=DEFAULT_MARGIN,
        clearance_weight=kw[0],
        clearance_distance=kw[1],
    )


def test_fast_marching_gives_the_bits_of_updating_every_neighbour() -> None:
    rng = np.random.default_rng(5)
    for trial in range(25):
        rows, cols = rng.integers(5, 35, 2)
        passable = rng.random((rows, cols)) > rng.uniform(0.0, 0.3)
        cost = 1.0 + rng.uniform(0.0, 3.0) * rng.random((rows, cols)) if trial % 2 else None
        cost = np.ones((rows, cols)) if cost is None else cost
        dist = np.full((rows, cols), np.inf)
        n_src = 1 + trial % 3
        cells = rng.choice(rows * cols, n_src, replace=False)
        dist.reshape(-1)[cells] = np.arange(n_src) * 0.37  # distinct values: a fixed order
        ref = bucket_fast_marching(passable, cost, dist)
        out = dist.copy()
        _wavefront.eikonal(passable, cost, out, cells.astype(np.int64))
        np.testing.assert_array_equal(out, ref)


def test_penalty_from_runs_is_the_formula_of_the_full_feature_transform() -> None:
    rng = np.random.default_rng(6)
    for _ in range(40):
        rows, cols = rng.integers(1, 50, 2)
        feat = rng.random((rows, cols)) < rng.uniform(0.05, 0.95)
        if not feat.any():
            continue
        values = rng.uniform(0.0, 10.0, (rows, cols))
        sq, index = _edt.nearest_feature(feat)
        ref = values.copy()
        ref[~feat] = values.reshape(-1)[index[~feat]] + 3.5 * np.sqrt(sq[~feat])
        _edt.extend_from_nearest(feat, values, 3.5)
        np.testing.assert_array_equal(values, ref)


def _check_repair(
    grid: OccupancyGrid,
    goal: np.ndarray,
    extra: np.ndarray,
    radius: float,
    kw: tuple[float, float],
) -> bool:
    """Repair φ after ``extra`` and compare with a rebuild; False when the goal is blocked."""
    nav = _nav(grid, goal, radius, kw)
    merged = OccupancyGrid(
        grid.occupied | extra,
        resolution=grid.resolution,
        origin=grid.origin,
        unknown=grid.unknown & ~extra,
    )
    try:
        ref = _nav(merged, goal, radius, kw)
    except GoalError:
        with pytest.raises(GoalError):
            nav.with_obstacles(extra)
        return False
    out = nav.with_obstacles(extra)
    np.testing.assert_array_equal(out.blocked, ref.blocked)
    np.testing.assert_array_equal(out.reachable, ref.reachable)
    np.testing.assert_array_equal(out.distance, ref.distance)
    np.testing.assert_array_equal(out._cost, ref._cost)
    on = ref.reachable
    np.testing.assert_allclose(out.values[on], ref.values[on], rtol=1e-9, atol=1e-9)
    # off the plan the field leads out: every cell that lost the goal has a lower neighbour
    assert np.all(np.isfinite(out.values))
    lost = np.argwhere(nav.reachable & ~out.reachable)
    padded = np.pad(out.values, 1, constant_values=np.inf)
    for r, c in lost:
        around = padded[r : r + 3, c : c + 3]
        assert around.min() < out.values[r, c]
    return True


def _extra_near_plan(nav: NavigationFunction, rng: np.random.Generator) -> np.ndarray:
    cells = np.argwhere(nav.reachable)
    extra = np.zeros(nav.grid.shape, dtype=bool)
    for _ in range(int(rng.integers(1, 3))):
        r, c = cells[rng.integers(len(cells))]
        h, w = rng.integers(1, 9, 2)
        extra[r : r + h, c : c + w] = True
    return extra


@pytest.mark.parametrize("kw", [PLAIN, CLEARANCE, SHORT_REACH])
def test_repair_equals_a_rebuild_on_random_grids(kw: tuple[float, float]) -> None:
    rng = np.random.default_rng(21)
    checked = 0
    for _ in range(40):
        rows, cols = rng.integers(20, 70, 2)
        occ = rng.random((rows, cols)) < rng.uniform(0.0, 0.08)
        grid = OccupancyGrid(occ, resolution=0.1)
        free = np.argwhere(grid.distance_to_boxes() > 0.3)
        if len(free) < 2:
            continue
        goal = grid.cell_to_world(free[rng.integers(len(free))])
        nav = _nav(grid, goal, 0.2, kw)
        checked += _check_repair(grid, goal, _extra_near_plan(nav, rng), 0.2, kw)
    assert checked > 20


@pytest.mark.parametrize("name", sorted(BUILTIN_MAPS))
def test_repair_equals_a_rebuild_on_the_builtin_maps(name: str) -> None:
    grid = builtin_map(name)
    rng = np.random.default_rng(len(name))
    free = np.argwhere(grid.distance_to_boxes() > 0.5)
    checked = 0
    for trial in range(6):
        goal = grid.cell_to_world(free[rng.integers(len(free))])
        kw = CLEARANCE if trial % 2 == 0 else PLAIN
        nav = _nav(grid, goal, 0.35, kw)
        checked += _check_repair(grid, goal, _extra_near_plan(nav, rng), 0.35, kw)
    assert checked >= 3


def test_repair_equals_a_rebuild_on_real_maps(real_map: Path) -> None:
    grid = load_map(real_map)
    rng = np.random.default_rng(8)
    free = np.argwhere(grid.distance_to_boxes() > 0.5)
    checked = 0
    for trial in range(4):
        goal = grid.cell_to_world(free[rng.integers(len(free))])
        kw = CLEARANCE if trial % 2 == 0 else PLAIN
        nav = _nav(grid, goal, 0.35, kw)
        checked += _check_repair(grid, goal, _extra_near_plan(nav, rng), 0.35, kw)
    assert checked >= 2


def test_two_repairs_in_a_row_equal_a_rebuild() -> None:
    # The distance kept after a repair is exact only as far as φ needs it; a second repair must
    # still see the first one's obstacles, and the exact distance is computed on demand.
    grid = builtin_map(sorted(BUILTIN_MAPS)[0])
    rng = np.random.default_rng(9)
    free = np.argwhere(grid.distance_to_boxes() > 0.5)
    goal = grid.cell_to_world(free[rng.integers(len(free))])
    nav = _nav(grid, goal, 0.35, CLEARANCE)
    occ = grid.blocked().copy()
    for _ in range(3):
        extra = _extra_near_plan(nav, rng)
        try:
            nav2 = nav.with_obstacles(occ | extra)
        except GoalError:
            continue
        occ |= extra
        nav = nav2
    ref = _nav(
        OccupancyGrid(occ, resolution=grid.resolution, origin=grid.origin), goal, 0.35, CLEARANCE
    )
    np.testing.assert_array_equal(nav.blocked, ref.blocked)
    np.testing.assert_array_equal(nav.reachable, ref.reachable)
    np.testing.assert_array_equal(nav._cost, ref._cost)
    np.testing.assert_array_equal(nav.distance, ref.distance)
    on = ref.reachable
    np.testing.assert_allclose(nav.values[on], ref.values[on], rtol=1e-9, atol=1e-9)


def _has_lower(nav: NavigationFunction) -> np.ndarray:
    """Cells with a lower 8-neighbour (off the plan, the field leads out through them)."""
    assert np.all(np.isfinite(nav.values))
    padded = np.pad(nav.values, 1, constant_values=np.inf)
    rows, cols = nav.values.shape
    lowest = np.full((rows, cols), np.inf)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            if dr or dc:
                lowest = np.minimum(lowest, padded[1 + dr : 1 + dr + rows, 1 + dc : 1 + dc + cols])
    out: np.ndarray = lowest < nav.values
    return out


def _check_change(
    nav: NavigationFunction, occupied: np.ndarray, kw: tuple[float, float]
) -> NavigationFunction | None:
    """Repair ``nav`` to ``occupied`` and compare with a rebuild; None when the goal is blocked."""
    grid = nav.grid
    changed = OccupancyGrid(occupied, resolution=grid.resolution, origin=grid.origin)
    try:
        ref = _nav(changed, np.array(nav.goal), nav.robot_radius, kw)
    except GoalError:
        with pytest.raises(GoalError):
            nav.with_occupied(occupied)
        return None
    out = nav.with_occupied(occupied)
    np.testing.assert_array_equal(out.occupied, occupied)
    np.testing.assert_array_equal(out.blocked, ref.blocked)
    np.testing.assert_array_equal(out.reachable, ref.reachable)
    np.testing.assert_array_equal(out._cost, ref._cost)
    np.testing.assert_array_equal(out.distance, ref.distance)
    on = ref.reachable
    np.testing.assert_allclose(out.values[on], ref.values[on], rtol=1e-9, atol=1e-9)
    assert out.max_reachable_value >= ref.max_reachable_value - 1e-9
    # Values that only fall keep every off-plan cell's lower neighbour; where cells are blocked
    # too, only those that lost the goal are given new off-plan values (see with_occupied).
    cleared_only = not (occupied & ~nav.occupied).any()
    led_out = _has_lower(nav) if cleared_only else nav.reachable
    off = ~out.reachable & led_out
    assert np.all(_has_lower(out)[off])
    return out


def _blobs(
    nav: NavigationFunction, rng: np.random.Generator, within: np.ndarray, count: int
) -> np.ndarray:
    """Random rectangles of 1 to 8 cells a side at cells of ``within`` near the plan."""
    near = np.argwhere(within & _edt_near(nav.reachable, 6))
    out = np.zeros(nav.grid.shape, dtype=bool)
    if not len(near):
        return out
    for _ in range(count):
        r, c = near[rng.integers(len(near))]
        h, w = rng.integers(1, 9, 2)
        out[max(r - h // 2, 0) : r + h - h // 2, max(c - w // 2, 0) : c + w - w // 2] = True
    return out


def _edt_near(mask: np.ndarray, cells: int) -> np.ndarray:
    """Cells within ``cells`` (Euclidean, cell centres) of a cell of ``mask``."""
    out: np.ndarray = _edt.squared_edt(np.ascontiguousarray(mask)) <= cells * cells
    return out


def _random_changes(nav: NavigationFunction, rng: np.random.Generator, mixed: bool) -> np.ndarray:
    """The occupied cells with some near the plan cleared (and, when ``mixed``, some added)."""
    occ = nav.occupied
    out = occ & ~(_blobs(nav, rng, occ, int(rng.integers(1, 4))) & occ)
    if mixed:
        out |= _blobs(nav, rng, ~occ, int(rng.integers(1, 3)))
    return out


@pytest.mark.parametrize("mixed", [False, True], ids=["cleared", "mixed"])
@pytest.mark.parametrize("kw", [PLAIN, CLEARANCE, SHORT_REACH])
def test_clearing_equals_a_rebuild_on_random_grids(kw: tuple[float, float], mixed: bool) -> None:
    rng = np.random.default_rng(31 + mixed)
    checked = 0
    for _ in range(30):
        rows, cols = rng.integers(20, 70, 2)
        occ = rng.random((rows, cols)) < rng.uniform(0.02, 0.12)
        grid = OccupancyGrid(occ, resolution=0.1)
        free = np.argwhere(grid.distance_to_boxes() > 0.3)
        if len(free) < 2:
            continue
        goal = grid.cell_to_world(free[rng.integers(len(free))])
        nav = _nav(grid, goal, 0.2, kw)
        checked += _check_change(nav, _random_changes(nav, rng, mixed), kw) is not None
    assert checked > 15


def _four_changes(grid: OccupancyGrid, rng: np.random.Generator) -> int:
    """Four random goals on a map, with and without the clearance cost, cleared then mixed.

    Returns:
        How many of the four changes were checked against a rebuild.
    """
    free = np.argwhere(grid.distance_to_boxes() > 0.5)
    checked = 0
    for trial in range(4):
        goal = grid.cell_to_world(free[rng.integers(len(free))])
        kw = CLEARANCE if trial % 2 == 0 else PLAIN
        nav = _nav(grid, goal, 0.35, kw)
        checked += _check_change(nav, _random_changes(nav, rng, trial >= 2), kw) is not None
    return checked


@pytest.mark.parametrize("name", sorted(BUILTIN_MAPS))
def test_clearing_equals_a_rebuild_on_the_builtin_maps(name: str) -> None:
    assert _four_changes(builtin_map(name), np.random.default_rng(40 + len(name))) >= 2


def test_clearing_equals_a_rebuild_on_real_maps(real_map: Path) -> None:
    assert _four_changes(load_map(real_map), np.random.default_rng(12)) >= 2


def test_an_obstacle_cleared_again_gives_the_first_plan_back(real_map: Path) -> None:
    # What the mapping layer does: a return appears on the plan, then fades.  Added, cleared in
    # two steps and added and cleared at once, each repair of the one before is a rebuild's.
    grid = load_map(real_map)
    rng = np.random.default_rng(13)
    free = np.argwhere(grid.distance_to_boxes() > 0.5)
    goal = grid.cell_to_world(free[rng.integers(len(free))])
    nav = _nav(grid, goal, 0.35, CLEARANCE)
    start = nav
    static = nav.occupied
    extra = _blobs(nav, rng, ~static, 3)
    half = extra & (np.arange(grid.shape[1]) % 2 == 0)
    steps = [static | extra, static | half, static | _blobs(nav, rng, ~static, 2), static]
    for occ in steps:
        out = _check_change(nav, occ, CLEARANCE)
        if out is not None:
            nav = out
    np.testing.assert_array_equal(nav.reachable, start.reachable)
    on = start.reachable
    np.testing.assert_allclose(nav.values[on], start.values[on], rtol=1e-9, atol=1e-9)
