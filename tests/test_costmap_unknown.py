"""Unknown cells of the static map: unseen space blocks, space beams have crossed is free.

And people are not walls: a way closed only by bodies seen moving is planned through them
before any way through unseen space.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from qpshare import OccupancyGrid, load_map
from qpshare.control.scan import Scan
from qpshare.planning.costmap import Costmap
from qpshare.planning.replan import Replanner
from qpshare.sim.scenarios import Scenario, resolve_shared_map
from qpshare.sim.sensors import Laser
from qpshare.sim.world import Circle, World


def _crossed(grid: OccupancyGrid, a: np.ndarray, b: np.ndarray) -> set[tuple[int, int]]:
    """Cells whose open box the segment a-b passes through, by clipping it to every box."""
    (x0, y0), (x1, y1) = grid.world_to_grid(np.array([a, b]))
    dx, dy = x1 - x0, y1 - y0
    out = set()
    rows, cols = grid.shape
    for r in range(rows):
        for c in range(cols):
            lo, hi = 0.0, 1.0
            for p, q in ((-dx, x0 - c), (dx, c + 1 - x0), (-dy, y0 - r), (dy, r + 1 - y0)):
                if p == 0.0:
                    if q < 0.0:
                        lo, hi = 1.0, 0.0
                else:
                    t = q / p
                    lo, hi = (max(lo, t), hi) if p < 0.0 else (lo, min(hi, t))
            if hi - lo > 1e-9:
                out.add((r, c))
    return out


def _unknown_block() -> OccupancyGrid:
    occ = np.zeros((40, 60), dtype=bool)
    unknown = np.zeros((40, 60), dtype=bool)
    unknown[5:35, 20:45] = True
    occ[:, 58] = True
    return OccupancyGrid(occ, resolution=0.05, unknown=unknown)


def test_beams_show_exactly_the_unknown_cells_they_cross_free_after_two_crossings() -> None:
    grid = _unknown_block()
    rng = np.random.default_rng(3)
    origin = np.array([0.4, 1.0])
    angles = rng.uniform(-0.6, 0.6, size=12)
    ranges = rng.uniform(1.2, 2.4, size=12)
    ranges[::3] = np.inf  # no return: the beam clears up to range_max
    scan = Scan(angles, ranges, (origin[0], origin[1], 0.0), 0.05, 2.5)
    counts: dict[tuple[int, int], int] = {}
    for a, r in zip(angles, ranges, strict=True):
        length = 2.5 if math.isinf(r) else r
        end = origin + length * np.array([math.cos(a), math.sin(a)])
        cells = _crossed(grid, origin, end)
        if not math.isinf(r):  # the cell of a return is not crossed
            cells.discard(tuple(int(v) for v in grid.world_to_cell(end)))
        for rc in cells:
            counts[rc] = counts.get(rc, 0) + 1
    costmap = Costmap(grid, noise_std=0.0)
    for k, least in ((0, 2), (1, 1)):  # two beams show a cell free: in one scan or in two
        costmap.update([scan], 0.05 * k)
        seen = {(int(r), int(c)) for r, c in np.argwhere(grid.unknown & ~costmap.unseen)}
        assert seen == {rc for rc, n in counts.items() if grid.unknown[rc] and n >= least}
    assert seen  # the test is about something
    assert np.array_equal(costmap.static, grid.occupied | costmap.unseen)
    ends = {
        tuple(int(v) for v in grid.world_to_cell(origin + r * np.array([math.cos(a), math.sin(a)])))
        for a, r in zip(angles, ranges, strict=True)
        if math.isfinite(r)
    }
    occupied = {(int(r), int(c)) for r, c in np.argwhere(costmap.occupied())}
    assert occupied <= ends  # returns mark their own cells, in seen space too
    assert not (costmap.occupied() & costmap.unseen).any()
    costmap.clear()
    assert np.array_equal(costmap.unseen, grid.unknown)


def test_rows_take_the_rim_of_the_occupied_and_unseen_squares_as_a_brute_force_does() -> None:
    grid = _unknown_block()
    laser = Laser(noise_std=0.0, range_max=4.0)
    world = World(grid, [])  # the true world: unknown space is open
    costmap = Costmap(grid, noise_std=0.0)
    for k in range(3):
        costmap.update([laser.scan(world, (0.3, 1.0, 0.0), 0.05 * k, None)], 0.05 * k)
    assert (grid.unknown & ~costmap.unseen).any()
    for q in (np.array([1.05, 1.0]), np.array([1.4, 0.9]), np.array([2.3, 1.0])):
        pts = costmap.squares(q, 0.9)
        cells = np.argwhere(grid.occupied | costmap.unseen)
        lo = grid.cell_to_world(cells) - grid.resolution / 2
        nearest = np.clip(q, lo, lo + grid.resolution)
        d = np.hypot(*(nearest - q).T)
        if not (d <= 0.9).any():
            assert len(pts) == 0
            continue
        assert np.isclose(np.hypot(*(pts - q).T).min(), d.min())
        # every square within reach with a 4-neighbour that blocks nothing is among the points
        blocked = np.pad(grid.occupied | costmap.unseen, 1, constant_values=True)
        inner = blocked[:-2, 1:-1] & blocked[2:, 1:-1] & blocked[1:-1, :-2] & blocked[1:-1, 2:]
        rim = ~inner[tuple(cells.T)] & (d <= 0.9)
        got = {tuple(p) for p in np.round(pts, 9)}
        assert {tuple(p) for p in np.round(nearest[rim], 9)} == got


def _two_corridors() -> OccupancyGrid:
    """Two 0.9 m corridors between two halls; the lower one has 2 m of unknown map far ahead."""
    occ = np.ones((60, 320), dtype=bool)
    occ[1:59, 1:40] = occ[1:59, 260:319] = False
    occ[36:54, 1:319] = occ[6:24, 1:319] = False
    unknown = np.zeros_like(occ)
    unknown[6:24, 200:240] = True
    return OccupancyGrid(occ, resolution=0.05, unknown=unknown)


def test_a_passage_open_only_through_unknown_space_is_taken_once_seen() -> None:
    # A 1.4 m corridor whose lower 0.6 m the map marks unknown; a circle blocks the known part.
    occ = np.zeros((60, 160), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[:20, :] = True
    occ[48:, :] = True
    unknown = np.zeros_like(occ)
    unknown[20:32, 40:120] = True
    grid = OccupancyGrid(occ, resolution=0.05, unknown=unknown)
    circle = Circle((3.6, 2.0), 0.2)  # leaves 0.2 m of known floor on either side
    scenario = Scenario.autonomous(
        grid, (0.8, 2.0, 0.0), (7.2, 2.0), "qp", obstacles=[circle], noise=0.01, duration=60.0
    )
    episode = scenario.simulator().run(0)
    assert episode.metrics["reason"] == "goal"
    assert episode.metrics["collisions"] == 0
    # the qp without the layer sees no way past the circle
    blind = Scenario.autonomous(
        grid, (0.8, 2.0, 0.0), (7.2, 2.0), "qp-nomap", obstacles=[circle], duration=60.0
    )
    assert blind.simulator().run(0).metrics["reason"] != "goal"


def test_on_a_real_map_the_plan_uses_seen_cells_and_never_unseen_ones() -> None:
    grid = load_map(resolve_shared_map("willow_full_navtut/willow-full.yaml"))
    world = World(grid, [])
    laser = Laser(noise_std=0.01)
    pose = (51.0, 27.5, math.pi / 2)
    planner = Replanner(grid, (50.9, 30.0), robot_radius=0.35, margin=0.02)
    rng = np.random.default_rng(0)
    for k in range(4):
        planner.update([laser.scan(world, pose, 0.05 * k, rng)], np.array(pose[:2]), 0.05 * k)
    planner.replan(np.array(pose[:2]), 0.2)
    nav = planner.nav
    assert nav is not None
    seen = grid.unknown & ~planner.costmap.unseen
    assert seen.any()
    assert not (nav.occupied & seen).any()  # seen cells are free to the plan
    assert np.array_equal(nav.occupied & grid.unknown, planner.costmap.unseen)
    assert not nav.reachable[planner.costmap.unseen].any()


def test_when_the_only_way_runs_through_unseen_cells_the_chair_goes_to_look() -> None:
    # Two 0.9 m corridors between two halls; a circle closes the upper one, the lower one has 2 m
    # of unknown map more than 9 m from the start, beyond the laser's 8 m: once the circle is
    # seen no known way reaches the goal, so the plan runs through the unseen cells.
    grid = _two_corridors()
    blocker = Circle((4.0, 2.25), 0.5)
    scenario = Scenario.autonomous(
        grid, (0.8, 1.5, 0.0), (14.5, 1.5), "qp", obstacles=[blocker], duration=80.0
    )
    sim = scenario.simulator()
    sim.reset(0)
    assert sim.planner is not None
    half = grid.resolution / 2
    through_unseen = False
    while not sim.done:
        sim.step()
        unseen = sim.planner.costmap.unseen
        nav = sim.planner.nav
        through_unseen |= nav is not None and bool(nav.reachable[unseen].any())
        # the chair's disc never reaches into a cell no beam has shown free
        near = grid.cell_to_world(np.argwhere(unseen)) if unseen.any() else np.zeros((0, 2))
        if len(near):
            box = np.hypot(*np.maximum(np.abs(near - sim.q) - half, 0.0).T)
            assert box.min() >= sim.chair.radius
    assert through_unseen
    episode = sim.episode()
    assert episode.metrics["reason"] == "goal", episode.metrics
    assert episode.metrics["collisions"] == 0
    assert not sim.planner.costmap.unseen[6:24, 200:240].any()  # the chair went and saw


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
