from __future__ import annotations

import math

import numpy as np
import pytest

from qpshare import OccupancyGrid
from qpshare.sim.world import Circle, ConstantVelocity, Polygon, Waypoints, World


def _brute_distance(
    p: np.ndarray, grid: OccupancyGrid, circles: list[Circle], polys: list[Polygon], t: float
) -> float:
    best = math.inf
    res = grid.resolution
    for r, c in np.argwhere(grid.occupied):
        lo = np.array([c, r]) * res
        d = np.maximum(np.maximum(lo - p, p - (lo + res)), 0.0)
        best = min(best, float(np.hypot(*d)))
    for circ in circles:
        best = min(best, max(0.0, float(np.hypot(*(p - circ.center_at(t)))) - circ.radius))
    for poly in polys:
        v = poly.vertices_at(t)
        # sample the edges densely, and test inside by winding
        for a, b in zip(v, np.roll(v, -1, axis=0), strict=True):
            s = np.linspace(0, 1, 2001)[:, None]
            best = min(best, float(np.min(np.hypot(*(a + s * (b - a) - p).T))))
        ang = np.arctan2(v[:, 1] - p[1], v[:, 0] - p[0])
        winding = np.sum(
            np.remainder(np.diff(np.append(ang, ang[0])) + math.pi, 2 * math.pi) - math.pi
        )
        if abs(winding) > math.pi:
            best = 0.0
    return best


def test_distance_and_collision_match_brute_force() -> None:
    rng = np.random.default_rng(0)
    for _ in range(60):
        occ = rng.random((20, 20)) < 0.05
        grid = OccupancyGrid(occ, resolution=0.1)
        circles = [
            Circle(
                tuple(rng.uniform(0, 2, 2)),
                float(rng.uniform(0.05, 0.3)),
                ConstantVelocity(*rng.uniform(-0.2, 0.2, 2)),
            )
            for _ in range(2)
        ]
        c = rng.uniform(0.3, 1.7, 2)
        polys = [
            Polygon(
                tuple(
                    map(
                        tuple,
                        c + rng.uniform(0.1, 0.3) * np.array([[1, 0], [0, 1], [-1, 0], [0, -1]]),
                    )
                )
            )
        ]
        world = World(grid, [*circles, *polys])
        t = float(rng.uniform(0, 2))
        for _ in range(5):
            p = rng.uniform(-0.2, 2.2, 2)
            ref = _brute_distance(p, grid, circles, polys, t)
            got = world.distance(p, t, max_distance=5.0)
            assert got == pytest.approx(ref, abs=2e-3)
            radius = float(rng.uniform(0.05, 0.5))
            if abs(ref - radius) > 2e-3:
                assert world.collides(p, radius, t) == (ref < radius)


def test_static_distance_searches_only_as_far_as_the_distance_transform_allows() -> None:
    # The search window shrinks to the cell's distance to the nearest box plus half a diagonal;
    # near and far from walls, on cell edges and corners, off the grid, and with a search radius
    # shorter than the gap, the distance must stay the brute-force one.
    rng = np.random.default_rng(16)
    for trial in range(30):
        rows, cols = rng.integers(10, 80, 2)
        occ = rng.random((rows, cols)) < rng.uniform(0.0, 0.03)
        grid = OccupancyGrid(occ, resolution=0.05)
        world = World(grid)
        for _ in range(20):
            cell = rng.uniform(-3, [cols + 3, rows + 3])
            if rng.random() < 0.4:
                cell = np.round(cell * 2) / 2  # on a cell edge or corner
            p = cell * 0.05
            reach = float(rng.choice([0.0, 0.1, 0.5, 2.0, 10.0]))
            ref = _brute_distance(p, grid, [], [], 0.0)
            got = world.distance(p, 0.0, max_distance=reach)
            if abs(ref - reach) < 1e-9:
                continue  # at the edge of the search, either answer is right
            if ref > reach:
                assert got == math.inf, (trial, p, reach, ref, got)
            else:
                assert got == pytest.approx(ref, abs=1e-12), (trial, p, reach, ref, got)


def test_waypoints_walk_and_stop_or_loop() -> None:
    walk = Waypoints(((1.0, 0.0), (1.0, 2.0)), speed=0.5, start_time=1.0)
    np.testing.assert_allclose(walk.offset(0.5), [0, 0])
    np.testing.assert_allclose(walk.offset(2.0), [0.5, 0])
    np.testing.assert_allclose(walk.offset(4.0), [1.0, 0.5])
    np.testing.assert_allclose(walk.offset(100.0), [1.0, 2.0])
    np.testing.assert_allclose(walk.velocity(4.0), [0, 0.5])
    np.testing.assert_allclose(walk.velocity(100.0), [0, 0])
    loop = Waypoints(((2.0, 0.0),), speed=1.0, loop=True)
    np.testing.assert_allclose(loop.offset(3.0), [1.0, 0.0])
    np.testing.assert_allclose(loop.velocity(3.0), [-1.0, 0.0])
    person = Circle((0.0, 0.0), 0.25, ConstantVelocity(0.0, 1.2))
    np.testing.assert_allclose(person.center_at(2.0), [0.0, 2.4])
    with pytest.raises(ValueError, match="radius"):
        Circle((0.0, 0.0), -1.0)
    with pytest.raises(ValueError, match="vertices"):
        Polygon(((0.0, 0.0), (1.0, 0.0)))
