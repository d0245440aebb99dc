"""People are not walls: a way closed only by bodies seen moving is planned through them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qpshare import OccupancyGrid
from qpshare.planning.costmap import Costmap
from qpshare.planning.replan import Replanner
from qpshare.sim.sensors import Laser
from qpshare.sim.world import Circle, World


def _two_corridors() -> OccupancyGrid:
    # Two 0.9 m corridors between two halls; the lower one has 2 m of unknown map far ahead.
    occ = np.ones((60, 320), dtype=bool)
    occ[1:59, 1:40] = occ[1:59, 260:319] = False
    occ[36:54, 1:319] = occ[6:24, 1:319] = False
    unknown = np.zeros_like(occ)
    unknown[6:24, 200:240] = True
    return OccupancyGrid(occ, resolution=0.05, unknown=unknown)


def test_the_layer_tells_exactly_which_of_its_occupied_cells_a_moving_body_marked() -> None:
    grid = _two_corridors()
    costmap = Costmap(grid)
    world = World(grid, [Circle((4.0, 2.25), 0.25), Circle((1.8, 1.0), 0.2)])
    rng = np.random.default_rng(3)
    pose = (1.5, 2.25, 0.0)
    for k in range(4):
        costmap.update([Laser(noise_std=0.01).scan(world, pose, 0.05 * k, rng)], 0.05 * k)
    occupied = costmap.occupied()
    pts = costmap.returns
    near = pts[np.hypot(*(pts - (4.0, 2.25)).T) < 0.4]
    assert len(near) and len(near) < len(pts)  # the circle in the hall is not marked
    costmap.mark_moving(np.vstack([near, [[-50.0, -50.0], [np.nan, 1.0]]]), 1.0)
    marked = np.zeros(grid.shape, dtype=bool)
    for r, c in grid.world_to_cell(near):
        marked[r, c] = True
    assert costmap.moving(0.5).any()
    assert np.array_equal(costmap.moving(0.5), occupied & marked)
    assert np.array_equal(costmap.moving(1.0), occupied & marked)
    assert not costmap.moving(1.01).any()  # marks older than asked for do not count
    costmap.clear()
    assert not costmap.moving(-math.inf).any()


@pytest.mark.parametrize("moving", [False, True])
def test_a_person_closing_the_only_known_way_is_planned_through_not_around(moving: bool) -> None:
    grid = _two_corridors()
    world = World(grid, [Circle((4.0, 2.25), 0.25)])  # closes the upper corridor to the disc
    planner = Replanner(grid, (14.5, 1.5), robot_radius=0.35, margin=0.02)
    q = np.array([1.5, 2.25])
    rng = np.random.default_rng(0)
    for k in range(6):
        t = 0.05 * k
        planner.update([Laser(noise_std=0.01).scan(world, (*q, 0.0), t, rng)], q, t)
        if moving:
            planner.note_moving(planner.costmap.returns, t)
    assert planner.costmap.occupied().any()
    planner.replan(q, 0.3)
    nav = planner.nav
    assert nav is not None and not planner.no_path
    through_unseen = bool(nav.reachable[planner.costmap.unseen].any())
    phi = nav.evaluate_point(float(q[0]), float(q[1]))[0]
    if moving:
        # the way through the person: along the upper corridor, 13.2 m, not the 14.5 m detour
        assert not through_unseen
        assert phi < 13.5
    else:
        assert through_unseen  # a body that never moved is an obstacle like a wall
        assert phi > 14.0
    # marks older than moving_hold no longer count: the person stood still since
    planner.replan(q, 0.3 + planner.moving_hold + 0.1)
    assert planner.nav is not None and bool(planner.nav.reachable[planner.costmap.unseen].any())
