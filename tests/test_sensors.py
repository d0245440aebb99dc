from __future__ import annotations

import math

import numpy as np
import pytest

from qpshare import OccupancyGrid
from qpshare.control.scan import Scan
from qpshare.reference import (
    numpy_grid_traversal,
    rays_vs_boxes,
    rays_vs_circles,
    rays_vs_segments,
)
from qpshare.sim._raycast import PAD, cast_fan, cast_grid, free_space
from qpshare.sim.sensors import IRSensors, Laser
from qpshare.sim.world import Circle, Polygon, World


def _agree(a: np.ndarray, b: np.ndarray, atol: float = 1e-9) -> bool:
    return bool(np.all((a == b) | np.isclose(a, b, rtol=0, atol=atol)))


def test_grid_rays_match_brute_force_boxes_including_grazing() -> None:
    rng = np.random.default_rng(0)
    for trial in range(400):
        rows, cols = rng.integers(2, 60, 2)
        occ = rng.random((rows, cols)) < rng.uniform(0.02, 0.3)
        if trial % 2 == 0:  # on grid corners and edges: rays graze corners and run along edges
            x0, y0 = float(rng.integers(0, cols + 1)), float(rng.integers(0, rows + 1))
            if trial % 4 == 0:
                x0 += 0.5
            dirs = rng.integers(-3, 4, (12, 2))
            dirs = dirs[np.any(dirs != 0, axis=1)]
            angles = np.arctan2(dirs[:, 1], dirs[:, 0])
        else:
            x0, y0 = rng.uniform(-3, cols + 3), rng.uniform(-3, rows + 3)
            angles = rng.uniform(-math.pi, math.pi, 12)
        space = free_space(occ)
        ours = np.array([cast_grid(space, x0, y0, math.cos(a), math.sin(a), 1e3) for a in angles])
        ref = rays_vs_boxes(occ, x0, y0, angles)
        assert _agree(ours, ref), (trial, x0, y0, angles, ours, ref)
        if 0 <= x0 <= cols and 0 <= y0 <= rows:
            npy = numpy_grid_traversal(occ, x0, y0, angles, 1e3)
            assert _agree(npy, ref), (trial, npy, ref)


def test_a_ray_through_a_corner_hits_the_diagonal_cell() -> None:
    occ = np.zeros((3, 3), bool)
    occ[2, 2] = True  # box [2,3] x [2,3]; from (0,0) along the diagonal
    # a ray from (1, 0) at 45 degrees touches only the corner (2, 1) of cell (row 1, col 2)?
    occ2 = np.zeros((3, 3), bool)
    occ2[1, 2] = True  # box [2,3] x [1,2]; the ray from (1,0) at 45° passes its corner (2,1)
    r = cast_grid(free_space(occ2), 1.0, 0.0, math.sqrt(0.5), math.sqrt(0.5), 10.0)
    assert r == pytest.approx(math.sqrt(2.0))
    # along an edge: from (0, 1) along +x the edge y = 1 touches cell (row 0) and (row 1)
    occ3 = np.zeros((3, 3), bool)
    occ3[0, 2] = True
    assert cast_grid(free_space(occ3), 0.0, 1.0, 1.0, 0.0, 10.0) == pytest.approx(2.0)


def test_fans_match_closed_form_shapes() -> None:
    rng = np.random.default_rng(1)
    for _ in range(150):
        rows, cols = rng.integers(5, 40, 2)
        occ = rng.random((rows, cols)) < 0.04
        x0, y0 = rng.uniform(0, cols), rng.uniform(0, rows)
        k, m = rng.integers(0, 6), rng.integers(0, 8)
        circles = np.column_stack(
            [rng.uniform(0, cols, k), rng.uniform(0, rows, k), rng.uniform(0.2, 3, k)]
        )
        segs = rng.uniform(0, 1, (m, 4)) * [cols, rows, cols, rows]
        heading, a0 = rng.uniform(-4, 4), -rng.uniform(0, math.pi)
        n = int(rng.integers(1, 120))
        da = rng.uniform(0.001, 2 * math.pi / n)
        max_t = rng.uniform(1, 50)
        ours = cast_fan(free_space(occ), x0, y0, heading, a0, da, n, max_t, circles, segs)
        ang = np.asarray(heading + a0 + np.arange(n) * da, dtype=np.float64)
        ref = np.minimum.reduce(
            [
                rays_vs_boxes(occ, x0, y0, ang),
                rays_vs_circles(x0, y0, ang, circles),
                rays_vs_segments(x0, y0, ang, segs),
            ]
        )
        ref[ref > max_t] = np.inf
        assert _agree(ours, ref)


def _room() -> World:
    occ = np.zeros((100, 100), bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    return World(OccupancyGrid(occ, resolution=0.05))


def test_laser_geometry_and_rep117_values() -> None:
    world = _room()  # walls: inner faces at 0.05 and 4.95
    laser = Laser(range_max=3.0, noise_std=0.0, offset=0.0)
    assert laser.n_beams == 361
    scan = laser.scan(world, (2.5, 2.5, 0.0))
    assert isinstance(scan, Scan)
    mid = laser.n_beams // 2
    assert scan.angles[mid] == pytest.approx(0.0)
    assert scan.ranges[mid] == pytest.approx(2.45)
    assert scan.ranges[0] == pytest.approx(2.45)  # straight to the right wall
    assert np.isposinf(scan.ranges[mid // 2])  # diagonal: 3.46 m, beyond 3 m
    pts = scan.points()
    assert len(pts) == np.isfinite(scan.ranges).sum()
    on_wall = (
        np.isclose(pts[:, 0], 4.95) | np.isclose(pts[:, 1], 0.05) | np.isclose(pts[:, 1], 4.95)
    )
    assert np.all(on_wall)
    near = World(world.grid, [Circle((2.52, 2.5), 0.01)])
    close = Laser(range_min=0.05, noise_std=0.0, offset=0.0).scan(near, (2.5, 2.5, 0.0))
    assert np.isneginf(close.ranges[mid])
    shown = close.obstacle_points()  # the -inf beams are placed at range_min
    assert np.hypot(*(shown - (2.5, 2.5)).T).min() == pytest.approx(0.05)
    noisy = Laser(dropout=0.5).scan(world, (2.5, 2.5, 0.3), rng=np.random.default_rng(3))
    assert np.isnan(noisy.ranges).sum() > 100


def test_laser_sees_moving_and_polygon_obstacles_and_rotated_maps() -> None:
    base = _room()
    world = World(
        base.grid,
        [Circle((3.5, 2.5), 0.2), Polygon(((2.0, 3.5), (3.0, 3.5), (3.0, 4.0), (2.0, 4.0)))],
    )
    laser = Laser(noise_std=0.0, offset=0.0)
    scan = laser.scan(world, (2.5, 2.5, 0.0))
    assert scan.ranges[180] == pytest.approx(0.8)
    up = laser.scan(world, (2.5, 2.5, math.pi / 2))
    assert up.ranges[180] == pytest.approx(1.0)
    yaw = 0.7
    rot_grid = OccupancyGrid(base.grid.occupied, resolution=0.05, origin=(1.0, -2.0, yaw))
    c, s = math.cos(yaw), math.sin(yaw)

    def move(p: tuple[float, float]) -> tuple[float, float]:
        return (1.0 + c * p[0] - s * p[1], -2.0 + s * p[0] + c * p[1])

    box = ((2.0, 3.5), (3.0, 3.5), (3.0, 4.0), (2.0, 4.0))
    rot_world = World(
        rot_grid, [Circle(move((3.5, 2.5)), 0.2), Polygon(tuple(move(v) for v in box))]
    )
    x, y = move((2.5, 2.5))
    rot = laser.scan(rot_world, (x, y, 0.3 + yaw))
    plain = laser.scan(world, (2.5, 2.5, 0.3))
    np.testing.assert_allclose(rot.ranges, plain.ranges, atol=1e-9)


def test_ir_reports_the_nearest_object_in_each_cone() -> None:
    world = World(_room().grid, [Circle((2.0, 2.5), 0.1)])
    ir = IRSensors(bearings=(math.pi, math.pi / 2), noise_std=0.0, offset=0.0)
    scan = ir.scan(world, (2.5, 2.5, 0.0))
    assert scan.ranges[0] == pytest.approx(0.4, abs=1e-9)
    assert np.isposinf(scan.ranges[1])  # the wall at 2.45 m is beyond 0.8 m


def test_block_skipping_on_large_sparse_grids_matches_brute_force() -> None:
    rng = np.random.default_rng(4)
    for _ in range(6):
        occ = np.zeros((300, 260), bool)
        for _ in range(12):
            r, c = rng.integers(0, 300), rng.integers(0, 260)
            occ[r : r + rng.integers(1, 30), c : c + rng.integers(1, 30)] = True
        occ |= rng.random(occ.shape) < 0.0005
        x0, y0 = float(rng.integers(0, 260)), float(rng.integers(0, 300))  # on a grid corner
        if rng.random() < 0.5:
            x0, y0 = x0 + rng.random(), y0 + rng.random()
        dirs = rng.integers(-7, 8, (40, 2))
        dirs = dirs[np.any(dirs != 0, axis=1)]
        angles = np.concatenate(
            [np.arctan2(dirs[:, 1], dirs[:, 0]), rng.uniform(-math.pi, math.pi, 40)]
        )
        space = free_space(occ)
        ours = np.array([cast_grid(space, x0, y0, math.cos(a), math.sin(a), 1e4) for a in angles])
        assert _agree(ours, rays_vs_boxes(occ, x0, y0, angles))
        no_skip = np.minimum(space, 1)  # no jumps: the plain cell-by-cell walk
        plain = np.array(
            [cast_grid(no_skip, x0, y0, math.cos(a), math.sin(a), 1e4) for a in angles]
        )
        assert _agree(ours, plain)


def test_rays_from_far_outside_the_grid_enter_it_once() -> None:
    # A ray from well outside, nearly along an axis, once recursed without end (a crash found
    # by the study when a chair left a map whose border is free space).
    rng = np.random.default_rng(8)
    occ = rng.random((40, 30)) < 0.1
    space = free_space(occ)
    origins = [(15.3, 59.27), (15.3, -19.6), (-20.2, 20.1), (52.4, 20.1), (-5.0, -5.0)]
    for x0, y0 in origins:
        toward = math.atan2(20.0 - y0, 15.0 - x0)
        angles = toward + np.concatenate(
            [[0.0, 1.5e-7, -1.5e-7, 1e-12], rng.uniform(-0.6, 0.6, 30)]
        )
        ours = np.array([cast_grid(space, x0, y0, math.cos(a), math.sin(a), 1e3) for a in angles])
        assert _agree(ours, rays_vs_boxes(occ, x0, y0, angles))


def _along_axis(occ: np.ndarray, x0: float, y0: float, dx: float, dy: float) -> float:
    # Brute force for a ray exactly along an axis: the boxes whose closed extent across the ray
    # holds its line, the nearest one ahead (0 when the origin touches one).
    r, c = np.nonzero(occ)
    if dx != 0.0:
        across, lo, ahead = (r <= y0) & (y0 <= r + 1), c.astype(float), dx > 0
        start = x0
    else:
        across, lo, ahead = (c <= x0) & (x0 <= c + 1), r.astype(float), dy > 0
        start = y0
    gap = (lo - start) if ahead else (start - (lo + 1.0))
    ok = across & (gap >= -1.0)
    return float(np.maximum(gap[ok], 0.0).min()) if ok.any() else math.inf


def test_walk_across_block_edges_matches_brute_force_boxes() -> None:
    # The walk looks a busy block up only when it leaves it and jumps over empty ones: rays
    # that start on, run along and pass through the corners of block edges (multiples of 32
    # cells), beside obstacles placed against those edges, must still find the first box.
    rng = np.random.default_rng(16)
    for trial in range(40):
        rows, cols = rng.integers(70, 200, 2)
        occ = np.zeros((rows, cols), bool)
        edges_r = np.arange(0, rows, 32)
        edges_c = np.arange(0, cols, 32)
        for _ in range(int(rng.integers(3, 15))):
            r = int(rng.choice(edges_r)) + int(rng.integers(-2, 2))
            c = int(rng.choice(edges_c)) + int(rng.integers(-2, 2))
            occ[max(r, 0) : r + rng.integers(1, 4), max(c, 0) : c + rng.integers(1, 4)] = True
        occ |= rng.random(occ.shape) < 0.001
        if trial % 3 == 0:
            x0, y0 = float(rng.choice(edges_c)), float(rng.choice(edges_r))  # a block corner
        elif trial % 3 == 1:
            x0, y0 = float(rng.choice(edges_c)), float(rng.integers(0, rows)) + 0.5
        else:
            x0, y0 = rng.uniform(0, cols), rng.uniform(0, rows)
        dirs = rng.integers(-4, 5, (30, 2))
        dirs = dirs[np.any(dirs != 0, axis=1)]
        angles = np.concatenate(
            [
                np.arctan2(dirs[:, 1], dirs[:, 0]),
                [0.0, math.pi / 2, math.pi, -math.pi / 2],
                rng.uniform(-math.pi, math.pi, 30),
            ]
        )
        space = free_space(occ)
        ref = rays_vs_boxes(occ, x0, y0, angles)
        ours = np.array([cast_grid(space, x0, y0, math.cos(a), math.sin(a), 1e4) for a in angles])
        assert _agree(ours, ref), (trial, x0, y0)
        for dx, dy in ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)):  # exactly along lines
            got = cast_grid(space, x0, y0, dx, dy, 1e4)
            assert _agree(np.array([got]), np.array([_along_axis(occ, x0, y0, dx, dy)])), trial
        no_circles, no_segments = np.zeros((0, 3)), np.zeros((0, 4))
        step = 2 * math.pi / 97
        fan = cast_fan(space, x0, y0, 0.0, -math.pi, step, 97, 150.0, no_circles, no_segments)
        fan_ref = rays_vs_boxes(occ, x0, y0, np.asarray(-math.pi + np.arange(97) * step, float))
        fan_ref[fan_ref > 150.0] = np.inf
        assert _agree(fan, fan_ref), trial
        npy = numpy_grid_traversal(occ, x0, y0, angles, 1e4)
        assert _agree(npy, ref), trial


def test_jumping_by_the_distance_transform_changes_no_range() -> None:
    # The walk jumps through free space by the distance to the nearest occupied box and times a
    # hit from the boundary it crosses: on random grids, from random poses (on lattice points,
    # inside cells, outside the grid), every range is the brute force's, and bit for bit the
    # range of the same walk that never jumps.
    rng = np.random.default_rng(23)
    for trial in range(60):
        rows, cols = rng.integers(20, 220, 2)
        occ = np.zeros((rows, cols), bool)
        for _ in range(int(rng.integers(0, 25))):
            r, c = rng.integers(0, rows), rng.integers(0, cols)
            occ[r : r + rng.integers(1, 20), c : c + rng.integers(1, 20)] = True
        occ |= rng.random(occ.shape) < rng.choice([0.0, 0.0005, 0.01])
        space = free_space(occ)
        assert np.array_equal(space[PAD:-PAD, PAD:-PAD] == 0, occ)
        if trial % 3 == 0:
            x0, y0 = float(rng.integers(0, cols + 1)), float(rng.integers(0, rows + 1))
        elif trial % 3 == 1:
            x0, y0 = rng.uniform(0, cols), rng.uniform(0, rows)
        else:
            x0, y0 = rng.uniform(-30, cols + 30), rng.uniform(-30, rows + 30)
        dirs = rng.integers(-5, 6, (30, 2))
        dirs = dirs[np.any(dirs != 0, axis=1)]
        angles = np.concatenate(
            [np.arctan2(dirs[:, 1], dirs[:, 0]), rng.uniform(-math.pi, math.pi, 60)]
        )
        ours = np.array([cast_grid(space, x0, y0, math.cos(a), math.sin(a), 1e4) for a in angles])
        assert _agree(ours, rays_vs_boxes(occ, x0, y0, angles)), (trial, x0, y0)
        plain = np.minimum(space, 1)
        walked = np.array([cast_grid(plain, x0, y0, math.cos(a), math.sin(a), 1e4) for a in angles])
        assert np.array_equal(ours, walked), trial
        for dx, dy in ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)):
            assert cast_grid(space, x0, y0, dx, dy, 1e4) == cast_grid(plain, x0, y0, dx, dy, 1e4)
        # a fan from heading 0 has beams at ±π/2 and π whose other component is ~1e-16: their
        # landing points round onto the grid line they have just left
        n = int(rng.choice([4, 8, 97, 361]))
        step = 2 * math.pi / n
        no_circles, no_segments = np.zeros((0, 3)), np.zeros((0, 4))
        fan = cast_fan(space, x0, y0, 0.0, -math.pi, step, n, 1e4, no_circles, no_segments)
        walked_fan = cast_fan(plain, x0, y0, 0.0, -math.pi, step, n, 1e4, no_circles, no_segments)
        assert np.array_equal(fan, walked_fan), trial
        fan_angles = np.asarray(-math.pi + np.arange(n) * step, float)
        assert _agree(fan, rays_vs_boxes(occ, x0, y0, fan_angles)), trial


def test_segments_near_the_range_limit_match_closed_form() -> None:
    # cast_fan skips segments whose bounding box lies beyond max_t + 1: place them around there
    rng = np.random.default_rng(11)
    occ = np.zeros((3, 3), bool)
    space = free_space(occ)
    for _ in range(200):
        max_t = float(rng.uniform(5, 40))
        x0, y0 = rng.uniform(0, 3, 2)
        m = int(rng.integers(1, 12))
        d = max_t + rng.uniform(-1.5, 2.0, m)
        bearing = rng.uniform(-math.pi, math.pi, m)
        mid = np.column_stack([x0 + d * np.cos(bearing), y0 + d * np.sin(bearing)])
        half = rng.uniform(0.0, 3.0, (m, 2)) * rng.choice([-1.0, 1.0], (m, 2))
        segs = np.hstack([mid - half, mid + half])
        heading, da = rng.uniform(-4, 4), 2 * math.pi / 720
        ours = cast_fan(space, x0, y0, heading, -math.pi, da, 720, max_t, np.zeros((0, 3)), segs)
        ang = np.asarray(heading - math.pi + np.arange(720) * da, dtype=np.float64)
        ref = np.minimum(rays_vs_segments(x0, y0, ang, segs), rays_vs_boxes(occ, x0, y0, ang))
        ref[ref > max_t] = np.inf
        assert _agree(ours, ref)


def test_laser_scans_are_the_scans_the_checking_constructor_builds() -> None:
    world = World(_room().grid, [Circle((3.0, 2.0), 0.3), Circle((1.5, 3.5), 0.2)])
    for laser, rng in (
        (Laser(range_min=1, range_max=3), np.random.default_rng(4)),
        (Laser(dropout=0.2), np.random.default_rng(5)),
        (Laser(noise_std=0.0), None),
    ):
        scan = laser.scan(world, (2.0, 2.5, 0.4), 0.25, rng)
        checked = Scan(
            scan.angles, scan.ranges, scan.origin, laser.range_min, laser.range_max, stamp=0.25
        )
        assert scan == checked
        for value in (*scan.origin, scan.range_min, scan.range_max, scan.stamp):
            assert type(value) is float
        assert scan.angles.dtype == np.float64 and scan.angles.shape == scan.ranges.shape
        # the ranges: the exact fan in metres, noise and dropout drawn in the same order
        exact = Laser(
            range_min=0.0, range_max=laser.range_max, noise_std=0.0, offset=laser.offset
        ).scan(world, (2.0, 2.5, 0.4), 0.25)
        again = np.random.default_rng(4 if laser.range_min == 1 else 5) if rng else None
        noise = np.zeros(laser.n_beams)
        drop = np.zeros(laser.n_beams, bool)
        if again is not None and laser.noise_std > 0:
            noise = again.normal(0.0, laser.noise_std, laser.n_beams)
        if again is not None and laser.dropout > 0:
            drop = again.random(laser.n_beams) < laser.dropout
        want = np.where(np.isfinite(exact.ranges), exact.ranges + noise, exact.ranges)
        want[want > laser.range_max] = np.inf
        want[want < laser.range_min] = -np.inf
        want[drop] = np.nan
        assert np.array_equal(scan.ranges, want, equal_nan=True)
    assert Laser().scan(world, (2.0, 2.5, 0.0), 1).stamp == 1.0  # an int time is converted
