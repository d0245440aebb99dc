"""The laser scan against an exact vectorised numpy traversal of the grid."""

from __future__ import annotations

import math
import statistics
import time

import numpy as np

from qpshare.apps.bench.cases import random_rect_grid

__all__ = ["bench_scan"]


def bench_scan(repeats: int = 1500, baseline_repeats: int = 200, seed: int = 0) -> dict[str, float]:
    """Time one 361-beam laser scan against an exact vectorised numpy scan, in the same run.

    The world: a 1000 x 1000 grid at 5 cm with random boxes, 8 m range, 10 moving circles and 10
    boxes (40 segments) unknown to the map.  The baseline is numpy written to be fast: every
    grid-line crossing of every beam as one array (:func:`qpshare.reference.numpy_grid_traversal`)
    and the shapes in closed form, with the obstacles' snapshot at the same instant.

    Args:
        repeats: Timed scans (each from another random free pose).
        baseline_repeats: Timed numpy scans.
        seed: Seed of the world and the poses.

    Returns:
        Median seconds per scan of ``qpshare`` and ``numpy``, and their ``ratio``.
    """
    from qpshare.reference import numpy_grid_traversal, rays_vs_circles, rays_vs_segments
    from qpshare.sim.sensors import Laser
    from qpshare.sim.world import Circle, ConstantVelocity, Polygon, World

    rng = np.random.default_rng(seed)
    grid = random_rect_grid(1000, rng)
    free = grid.cell_to_world(np.argwhere(grid.inflate(0.5).free))
    obstacles: list[Circle | Polygon] = []
    for _ in range(10):
        c = free[rng.integers(len(free))]
        obstacles.append(
            Circle(
                (float(c[0]), float(c[1])),
                float(rng.uniform(0.2, 0.4)),
                ConstantVelocity(*rng.uniform(-1.0, 1.0, 2)),
            )
        )
    for _ in range(10):
        c = free[rng.integers(len(free))]
        w, h = rng.uniform(0.3, 1.0, 2)
        obstacles.append(
            Polygon(((c[0], c[1]), (c[0] + w, c[1]), (c[0] + w, c[1] + h), (c[0], c[1] + h)))
        )
    world = World(grid, obstacles)
    laser = Laser(noise_std=0.0, offset=0.0)
    poses = [
        (*free[rng.integers(len(free))], float(rng.uniform(-math.pi, math.pi))) for _ in range(64)
    ]
    laser.scan(world, poses[0], 0.0)
    ours = []
    for k in range(repeats):
        pose = poses[k % len(poses)]
        t = 0.01 * k
        t0 = time.perf_counter()
        laser.scan(world, pose, t)
        ours.append(time.perf_counter() - t0)
    res = grid.resolution
    theirs = []
    for k in range(baseline_repeats):
        x, y, th = poses[k % len(poses)]
        t = 0.01 * k
        t0 = time.perf_counter()
        snap = world.snapshot(t)
        g = grid.world_to_grid(np.array([x, y]))
        ang = th - grid.origin[2] + laser.angles
        r = numpy_grid_traversal(grid.occupied, float(g[0]), float(g[1]), ang, 8.0 / res) * res
        r = np.minimum(r, rays_vs_circles(x, y, laser.angles + th, snap.circles))
        r = np.minimum(r, rays_vs_segments(x, y, laser.angles + th, snap.segments))
        theirs.append(time.perf_counter() - t0)
    a, b = statistics.median(ours), statistics.median(theirs)
    return {"qpshare": a, "numpy": b, "ratio": b / a}
