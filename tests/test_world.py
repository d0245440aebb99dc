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
