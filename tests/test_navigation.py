from __future__ import annotations

import math
import zlib
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from qpshare import GoalError, NavigationFunction, OccupancyGrid, load_map
from qpshare.apps.bench import random_rect_grid
from qpshare.planning.builtin_maps import builtin_map
from qpshare.planning.navigation import DEFAULT_MARGIN
from qpshare.reference import csgraph_distances

NEIGHBOURS = [(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc]


def _random_grid(rng: np.random.Generator) -> OccupancyGrid:
    rows, cols = rng.integers(4, 40, 2)
    occ = rng.random((rows, cols)) < rng.uniform(0.0, 0.35)
    return OccupancyGrid(occ, resolution=float(rng.uniform(0.02, 0.2)))


def box_distance_brute_force(blocked: np.ndarray, resolution: float) -> np.ndarray:
    """Distance from every cell centre to the nearest blocked cell's square, over all pairs [m]."""
    cells = np.argwhere(blocked)
    index = np.indices(blocked.shape)
    rows, cols = index[0], index[1]
    if len(cells) == 0:
        return np.full(blocked.shape, np.inf)
    dr = np.maximum(np.abs(rows[..., None] - cells[:, 0]) - 0.5, 0.0)
    dc = np.maximum(np.abs(cols[..., None] - cells[:, 1]) - 0.5, 0.0)
    out: np.ndarray = np.sqrt((dr**2 + dc**2).min(axis=-1)) * resolution
    return out


def path_box_clearance(grid: OccupancyGrid, path: np.ndarray) -> np.ndarray:
    """Exact distance from every point of a path to the nearest blocked cell's square [m]."""
    cells = np.argwhere(grid.blocked())
    tree = cKDTree(grid.cell_to_world(cells))
    nearest, _ = tree.query(path)
    g = grid.world_to_grid(path)
    out = np.empty(len(path))
    for i in range(len(path)):
        near = cells[tree.query_ball_point(path[i], nearest[i] + grid.resolution)]
        dc = np.maximum(np.abs(g[i, 0] - (near[:, 1] + 0.5)) - 0.5, 0.0)
        dr = np.maximum(np.abs(g[i, 1] - (near[:, 0] + 0.5)) - 0.5, 0.0)
        out[i] = np.sqrt(dc**2 + dr**2).min() * grid.resolution
    return out


def test_box_distance_is_the_brute_force_distance_to_the_nearest_square() -> None:
    rng = np.random.default_rng(9)
    for _ in range(200):
        rows, cols = rng.integers(1, 30, 2)
        occ = rng.random((rows, cols)) < rng.uniform(0.0, 0.3)
        grid = OccupancyGrid(occ, resolution=float(rng.uniform(0.02, 0.2)))
        np.testing.assert_allclose(
            grid.distance_to_boxes(),
            box_distance_brute_force(occ, grid.resolution),
            rtol=1e-12,
            atol=1e-12,
        )


def test_nearest_feature_is_scipys_feature_transform() -> None:
    from scipy import ndimage

    from qpshare.planning._edt import nearest_feature

    rng = np.random.default_rng(8)
    for _ in range(100):
        rows, cols = rng.integers(1, 30, 2)
        feat = rng.random((rows, cols)) < rng.uniform(0.01, 0.3)
        if not feat.any():
            continue
        sq, index = nearest_feature(feat)
        ref = ndimage.distance_transform_edt(~feat)
        np.testing.assert_allclose(np.sqrt(sq), ref, rtol=1e-12, atol=1e-12)
        r, c = np.divmod(index, cols)
        assert feat[r, c].all()
        rr, cc = np.indices(feat.shape)
        np.testing.assert_allclose(np.hypot(rr - r, cc - c), ref, rtol=1e-12, atol=1e-12)


def test_a_door_ten_centimetres_wider_than_the_chair_stays_open() -> None:
    occ = np.zeros((60, 40), dtype=bool)
    occ[:, 20] = True
    occ[22:38, 20] = False  # 16 cells of 5 cm: a 0.8 m door for a 0.7 m chair
    grid = OccupancyGrid(occ, resolution=0.05)
    nav = NavigationFunction(grid, (1.75, 1.5), robot_radius=0.35, margin=DEFAULT_MARGIN)
    nav.check_reachable((0.25, 1.5))
    with pytest.raises(GoalError):
        NavigationFunction(grid, (1.75, 1.5), robot_radius=0.35, margin=0.03, start=(0.25, 1.5))


def _random_free_cell(free: np.ndarray, rng: np.random.Generator) -> tuple[int, int] | None:
    cells = np.argwhere(free)
    if len(cells) == 0:
        return None
    r, c = cells[rng.integers(len(cells))]
    return int(r), int(c)


def test_phi_is_the_csgraph_shortest_path_length() -> None:
    rng = np.random.default_rng(10)
    checked = 0
    for _ in range(150):
        grid = _random_grid(rng)
        goal = _random_free_cell(grid.free, rng)
        if goal is None:
            continue
        nav = NavigationFunction(grid, grid.cell_to_world(goal), metric="8-connected")
        ref = csgraph_distances(grid.occupied, goal) * grid.resolution
        reach = np.isfinite(ref)
        np.testing.assert_array_equal(nav.reachable, reach)
        np.testing.assert_allclose(nav.values[reach], ref[reach], rtol=1e-12, atol=1e-12)
        checked += 1
    assert checked > 100


def test_phi_with_clearance_cost_matches_csgraph_with_the_same_costs() -> None:
    rng = np.random.default_rng(11)
    for _ in range(60):
        grid = _random_grid(rng)
        radius = float(rng.uniform(0, 2)) * grid.resolution
        weight, reach_d = float(rng.uniform(0.5, 5)), float(rng.uniform(0.05, 1.0))
        if not grid.occupied.any():
            continue
        dist = box_distance_brute_force(grid.occupied, grid.resolution)
        blocked = dist <= radius + 1e-12
        goal = _random_free_cell(~blocked, rng)
        if goal is None:
            continue
        nav = NavigationFunction(
            grid,
            grid.cell_to_world(goal),
            robot_radius=radius,
            clearance_weight=weight,
            clearance_distance=reach_d,
            metric="8-connected",
        )
        cost = 1.0 + weight * np.clip(1.0 - np.maximum(dist - radius, 0.0) / reach_d, 0.0, 1.0)
        ref = csgraph_distances(blocked, goal, cost) * grid.resolution
        reach = np.isfinite(ref)
        np.testing.assert_array_equal(nav.reachable, reach)
        np.testing.assert_allclose(nav.values[reach], ref[reach], rtol=1e-9)


def test_every_reachable_cell_but_the_goal_has_a_strictly_lower_neighbour() -> None:
    rng = np.random.default_rng(12)
    grids = [random_rect_grid(120, rng, n_rects=25) for _ in range(3)] + [builtin_map("paper_room")]
    for grid in grids:
        goal = _random_free_cell(grid.inflate(0.35).free, rng)
        assert goal is not None
        nav = NavigationFunction(grid, grid.cell_to_world(goal), robot_radius=0.35)
        phi, reach = nav.values, nav.reachable
        rows, cols = phi.shape
        padded = np.pad(np.where(reach, phi, np.inf), 1, constant_values=np.inf)
        lowest = np.full(phi.shape, np.inf)
        for dr, dc in NEIGHBOURS:
            lowest = np.minimum(lowest, padded[1 + dr : 1 + dr + rows, 1 + dc : 1 + dc + cols])
        has_lower = lowest < phi
        has_lower[goal] = True
        assert np.all(has_lower[reach])
        assert phi[goal] == 0.0
        assert np.count_nonzero(phi == 0.0) == 1


def test_values_are_finite_everywhere_and_higher_off_the_plan() -> None:
    grid = builtin_map("paper_room")
    nav = NavigationFunction(grid, (8.5, 3.2), robot_radius=0.35)
    assert np.all(np.isfinite(nav.values))
    assert nav.values[~nav.reachable].min() > nav.max_reachable_value


def test_following_the_gradient_reaches_the_goal_on_real_maps(real_map: Path) -> None:
    grid = load_map(real_map)
    rng = np.random.default_rng(zlib.crc32(real_map.parent.name.encode()))
    margin = DEFAULT_MARGIN
    goal = _random_free_cell(grid.distance_to_boxes() > 0.35 + margin + 1e-9, rng)
    assert goal is not None
    nav = NavigationFunction(grid, grid.cell_to_world(goal), robot_radius=0.35, margin=margin)
    cells = np.argwhere(nav.reachable)
    picks = cells[rng.integers(len(cells), size=50)]
    starts = grid.cell_to_world(picks)
    for k, start in enumerate(starts):
        if k % 2:  # every other start off its cell centre, near a square not on the plan
            start = start + rng.uniform(-0.49, 0.49, 2) * grid.resolution
        path = nav.descend(start, max_steps=400_000)
        assert tuple(grid.world_to_cell(path[-1])) == goal, f"stuck from {start} at {path[-1]}"
        if k % 2 == 0:  # from a cell of the plan, the disc and the margin fit all the way
            assert path_box_clearance(grid, path).min() >= 0.35 + margin - 1e-9
        # phi falls along the way; a start on a ridge between two routes may climb a hair first
        climb = np.diff(nav.value(path))
        assert np.all(climb < 0.25 * grid.resolution)
        assert len(climb) == 0 or np.mean(climb < 0.0) > 0.99


def test_following_the_gradient_leads_out_of_obstacles() -> None:
    grid = builtin_map("paper_room")
    nav = NavigationFunction(grid, (8.5, 3.2), robot_radius=0.35)
    rng = np.random.default_rng(4)
    inside = np.argwhere(nav.blocked)
    for cell in inside[rng.integers(len(inside), size=40)]:
        start = grid.cell_to_world(cell)
        grad = nav.gradient(start)
        assert np.all(np.isfinite(grad))
        assert np.hypot(*grad) > 0
        path = nav.descend(start, max_steps=200_000)
        assert tuple(grid.world_to_cell(path[-1])) == nav._goal_cell


def test_gradient_points_downhill_on_the_plan() -> None:
    grid = builtin_map("paper_room")
    nav = NavigationFunction(grid, (8.5, 3.2), robot_radius=0.35)
    cells = np.argwhere(nav.reachable)
    pts = grid.cell_to_world(cells)
    grad = nav.gradient(pts)
    norm = np.hypot(grad[:, 0], grad[:, 1])
    away = norm > 0
    assert np.count_nonzero(~away) == 1  # only the goal cell
    step = pts[away] - 0.5 * grid.resolution * grad[away] / norm[away, None]
    assert np.all(nav.value(step) < nav.value(pts[away]))
    # path-length metric: the slope is 1 per metre along axes and diagonals
    assert np.median(norm[away]) == pytest.approx(1.0, abs=0.1)


def test_shapes_and_rotated_maps() -> None:
    rng = np.random.default_rng(6)
    occ = random_rect_grid(60, rng, n_rects=8).occupied
    plain = OccupancyGrid(occ, resolution=0.1)
    yaw = 0.8
    rotated = OccupancyGrid(occ, resolution=0.1, origin=(2.0, -1.0, yaw))
    goal_cell = _random_free_cell(plain.inflate(0.3).free, rng)
    assert goal_cell is not None
    a = NavigationFunction(plain, plain.cell_to_world(goal_cell), robot_radius=0.3)
    b = NavigationFunction(rotated, rotated.cell_to_world(goal_cell), robot_radius=0.3)
    np.testing.assert_allclose(a.values, b.values)
    g = rng.uniform(0, 6, (20, 2))
    ga = a.gradient(plain.grid_to_world(g / 0.1))
    gb = b.gradient(rotated.grid_to_world(g / 0.1))
    c, s = math.cos(yaw), math.sin(yaw)
    np.testing.assert_allclose(
        gb, np.stack([c * ga[:, 0] - s * ga[:, 1], s * ga[:, 0] + c * ga[:, 1]], 1), atol=1e-12
    )
    assert a.gradient(np.array([1.0, 1.0])).shape == (2,)
    assert a.value(np.array([1.0, 1.0])).shape == ()
    assert a.gradient(np.zeros((3, 4, 2))).shape == (3, 4, 2)
    with pytest.raises(ValueError, match="finite"):
        a.gradient(np.array([np.nan, 1.0]))


def test_goal_errors() -> None:
    grid = builtin_map("paper_room")
    with pytest.raises(GoalError, match="outside"):
        NavigationFunction(grid, (20.0, 3.0), robot_radius=0.35)
    with pytest.raises(GoalError, match="inside an obstacle"):
        NavigationFunction(grid, (2.2, 1.7), robot_radius=0.35)  # on a table
    with pytest.raises(GoalError, match="inside an obstacle"):
        NavigationFunction(grid, (0.3, 4.0), robot_radius=0.35)  # too close to the wall
    with pytest.raises(GoalError, match="finite"):
        NavigationFunction(grid, (float("nan"), 3.0))
    with pytest.raises(GoalError, match="cannot be reached"):
        NavigationFunction(grid, (8.5, 3.2), robot_radius=0.6, start=(2.0, 4.0))  # door too narrow
    nav = NavigationFunction(grid, (8.5, 3.2), robot_radius=0.35, start=(2.0, 4.0))
    with pytest.raises(GoalError, match="cannot be reached"):
        nav.check_reachable((2.2, 1.7))
    with pytest.raises(ValueError, match="robot_radius"):
        NavigationFunction(grid, (8.5, 3.2), robot_radius=-1.0)
    assert issubclass(GoalError, ValueError)


def test_multi_source_dijkstra_matches_csgraph_min_only() -> None:
    from scipy.sparse import csgraph

    from qpshare.planning._wavefront import dijkstra
    from qpshare.reference import grid_graph

    rng = np.random.default_rng(13)
    for _ in range(20):
        rows, cols = rng.integers(30, 90, 2)
        blocked = rng.random((rows, cols)) < 0.2
        free = np.flatnonzero(~blocked)
        sources = rng.choice(free, size=max(1, len(free) // 2), replace=False)
        start = rng.uniform(0, 5, len(sources))
        cost = 1.0 + rng.random((rows, cols))
        dist = np.full((rows, cols), np.inf)
        dist.flat[sources] = start
        dijkstra(~blocked, cost, dist, sources.astype(np.int64), False)
        # csgraph: a virtual root joined to each source by an edge of its start value
        graph = grid_graph(blocked, cost).tolil()
        graph.resize(rows * cols + 1, rows * cols + 1)
        graph[rows * cols, sources] = start + 1e-300
        ref = csgraph.dijkstra(graph.tocsr(), directed=True, indices=rows * cols)[:-1]
        ref[sources] = np.minimum(ref[sources], start)
        np.testing.assert_allclose(dist.reshape(-1), ref, rtol=1e-12)


def test_eikonal_metric_approximates_euclidean_distance_in_open_space() -> None:
    grid = OccupancyGrid(np.zeros((161, 161), bool), resolution=0.05)
    goal = grid.cell_to_world((80, 80))
    nav = NavigationFunction(grid, goal)
    centres = grid.cell_to_world(np.argwhere(np.ones(grid.shape, bool))).reshape(161, 161, 2)
    euclid = np.hypot(*(centres - goal).transpose(2, 0, 1))
    far = euclid > 1.0
    rel = np.abs(nav.values - euclid)[far] / euclid[far]
    assert rel.max() < 0.05  # first-order fast marching
    # the field points at the goal, not along one of 8 directions
    pts = goal + np.array([[2.0, 0.7], [-1.3, 2.9], [0.4, -3.1]])
    g = nav.gradient(pts)
    d = pts - goal
    cosine = np.sum(g * d, axis=1) / np.hypot(*g.T) / np.hypot(*d.T)
    assert np.all(cosine > np.cos(np.radians(3.0)))


def test_unknown_metric_is_rejected() -> None:
    with pytest.raises(ValueError, match="metric"):
        NavigationFunction(builtin_map("paper_room"), (8.5, 3.2), metric="manhattan")
