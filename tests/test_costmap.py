"""The mapping layer, replanning, and the door the planner and the rows agree on."""

from __future__ import annotations

import zlib
from pathlib import Path

import numpy as np
import pytest

from qpshare import GoalError, OccupancyGrid, load_map
from qpshare.control.chair import ChairParams
from qpshare.control.scan import Scan
from qpshare.control.tick import Mode
from qpshare.planning.builtin_maps import builtin_map
from qpshare.planning.costmap import Costmap
from qpshare.planning.navigation import DEFAULT_MARGIN, NavigationFunction
from qpshare.sim.scenarios import Scenario
from qpshare.sim.sensors import Laser
from qpshare.sim.simulator import Simulator
from qpshare.sim.world import Circle, World


def _scans(world: World, pose: tuple[float, float, float], t: float, rng: np.random.Generator):  # type: ignore[no-untyped-def]
    return [Laser(noise_std=0.01).scan(world, pose, t, rng)]


def test_returns_mark_ray_tracing_clears_and_known_walls_stay_out_of_the_layer() -> None:
    grid = builtin_map("paper_room")
    world = World(grid, [Circle((4.0, 4.0), 0.3)])
    costmap = Costmap(grid, noise_std=0.01)
    rng = np.random.default_rng(0)
    pose = (2.0, 4.0, 0.0)
    for k in range(6):
        costmap.update(_scans(world, pose, 0.05 * k, rng), 0.05 * k)
    occ = costmap.occupied()
    assert occ.any()
    assert not (occ & grid.blocked()).any()
    # every occupied cell lies within a cell of the circle's surface (exact geometry)
    centres = grid.cell_to_world(np.argwhere(occ))
    assert np.all(np.abs(np.hypot(*(centres - (4.0, 4.0)).T) - 0.3) <= grid.resolution)
    # the returns of the walls are explained by the static map; only the circle's are kept
    assert np.all(np.abs(np.hypot(*(costmap.returns - (4.0, 4.0)).T) - 0.3) < 0.05)
    # the circle walks away: beams through its cells clear them
    empty = World(grid, [])
    for k in range(10):
        costmap.update(_scans(empty, pose, 1.0 + 0.05 * k, rng), 1.0 + 0.05 * k)
    assert not costmap.occupied().any()


def test_one_noisy_return_does_not_make_a_wall_and_evidence_fades() -> None:
    grid = OccupancyGrid(np.zeros((40, 40), dtype=bool), resolution=0.05)
    world = World(grid, [Circle((1.5, 1.0), 0.1)])
    costmap = Costmap(grid, noise_std=0.0, half_life=2.0)
    pose = (0.5, 1.01, 0.0)
    one = Scan(np.zeros(1), np.array([0.92]), pose, 0.05, 8.0)  # a single return at (1.42, 1.01)
    costmap.update([one], 0.0)
    assert not costmap.occupied().any()  # one return is not enough evidence
    costmap.update([one], 0.05)
    assert costmap.occupied()[20, 28]
    costmap.update(_scans(world, pose, 0.1, np.random.default_rng(1)), 0.1)
    assert costmap.occupied().any()
    costmap.update([], 20.0)  # unseen for ten half-lives: forgotten, not burnt in
    assert not costmap.occupied().any()


def test_obstacle_points_are_the_nearest_points_of_the_static_squares() -> None:
    grid = builtin_map("paper_room")
    costmap = Costmap(grid)
    q = np.array([0.62, 4.0])
    pts = costmap.obstacle_points(q, 0.9)
    assert len(pts)
    occ = np.argwhere(grid.blocked())
    lo = grid.cell_to_world(occ) - grid.resolution / 2
    hi = lo + grid.resolution
    nearest = np.clip(q, lo, hi)
    d = np.hypot(*(nearest - q).T)
    assert np.isclose(np.hypot(*(pts - q).T).min(), d.min())
    assert np.isclose(
        np.sum(d <= 0.9), len(pts), rtol=0.0, atol=np.sum((d <= 0.9) & ~_rim(grid)[tuple(occ.T)])
    )


def _rim(grid: OccupancyGrid) -> np.ndarray:
    b = np.pad(grid.blocked(), 1, constant_values=True)
    inner = b[:-2, 1:-1] & b[2:, 1:-1] & b[1:-1, :-2] & b[1:-1, 2:]
    out: np.ndarray = grid.blocked() & ~inner
    return out


def _door_grid(width_cells: int) -> OccupancyGrid:
    occ = np.zeros((120, 120), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[:, 60] = True
    occ[60 - width_cells // 2 : 60 - width_cells // 2 + width_cells, 60] = False
    return OccupancyGrid(occ, resolution=0.05)


def _sim(grid: OccupancyGrid, world: World, name: str, start, goal, noise: float) -> Simulator:  # type: ignore[no-untyped-def]
    scenario = Scenario.autonomous(
        grid, start, goal, name, obstacles=world.obstacles, noise=noise, duration=40.0
    )
    return scenario.simulator()


def test_a_door_ten_centimetres_wider_than_the_chair_passes_under_2_cm_of_noise() -> None:
    grid = _door_grid(16)  # 0.8 m for the 0.7 m disc
    y = 3.0
    for name in ("qp", "paper+map"):
        sim = _sim(grid, World(grid, []), name, (1.2, y + 0.1, 0.0), (5.0, y), 0.02)
        for seed in range(3):
            ep = sim.run(seed)
            assert ep.metrics["reason"] == "goal", (name, seed, ep.metrics)
            assert ep.metrics["min_clearance"] > 0.0


def test_a_gap_three_centimetres_wider_than_the_chair_beside_a_circle_passes_under_noise() -> None:
    # the study's corridor 10: a circle leaves 0.76 m to the wall for the 0.7 m disc, the only
    # way on; with 1 cm of range noise the chair used to stop there, held off the wall by the
    # noisiest returns it had seen of it, 3-4 cm in front of it: remembered, and never cleared
    # by the beams that end on the wall behind them
    occ = np.zeros((60, 220), dtype=bool)
    occ[:20, :] = occ[-2:, :] = occ[:, :2] = occ[:, -2:] = True  # walls at y = 1.0 and 2.9 m
    grid = OccupancyGrid(occ, resolution=0.05)
    circle = Circle((5.5, 2.9 - 0.76 - 0.34), 0.34)  # 0.76 m to the upper wall, 0.46 m below
    world = World(grid, [circle])
    for seed in range(3):
        sim = _sim(grid, world, "qp", (1.0, 2.4, 0.0), (10.0, 2.4), 0.01)
        ep = sim.run(seed)
        assert ep.metrics["reason"] == "goal", (seed, ep.metrics)
        assert ep.metrics["collisions"] == 0


def test_only_returns_the_layer_bears_out_are_worth_remembering() -> None:
    occ = np.zeros((160, 160), dtype=bool)
    occ[:2, :] = occ[-2:, :] = occ[:, :2] = occ[:, -2:] = True  # wall faces 0.1 m in
    grid = OccupancyGrid(occ, resolution=0.05)
    # a circle in the open, seen once: every return of it, glancing ones too
    world = World(grid, [Circle((4.0, 4.0), 0.3)])
    costmap = Costmap(grid, noise_std=0.01)
    costmap.update(_scans(world, (2.6, 4.0, 0.0), 0.0, np.random.default_rng(3)), 0.0)
    on_circle = np.hypot(*(costmap.returns - (4.0, 4.0)).T) < 0.35
    assert on_circle.sum() > 20
    assert costmap.bears_out(costmap.returns[on_circle]).all()
    # one return 3.5 cm in front of a known wall, seen once, is that wall's noise; seen again
    # and again (something standing against the wall), the layer holds its cell and it counts
    beam = Scan(np.array([np.pi]), np.array([0.865]), (1.0, 2.02, 0.0), 0.05, 8.0)
    for k in range(3):
        costmap.update([beam], 0.1 + 0.05 * k)
        assert len(costmap.returns) == 1
        assert costmap.bears_out(costmap.returns).tolist() == [k > 0]
    assert costmap.bears_out([[-5.0, -5.0]]).tolist() == [True]  # off the map: not judged
    # against the layer's own log-odds and the static map grown by the explain reach (2 cells)
    rng = np.random.default_rng(5)
    points = np.vstack([rng.uniform(-0.5, 8.5, (4000, 2)), [[np.nan, 1.0], [np.inf, 2.0]]])
    rc = grid.world_to_cell(np.nan_to_num(points, nan=-1.0, posinf=-1.0))
    inside = grid.contains(rc)
    near = np.zeros_like(occ)
    for r, c in np.argwhere(occ):
        near[max(r - 2, 0) : r + 3, max(c - 2, 0) : c + 3] = True
    want = np.ones(len(points), dtype=bool)
    r_in, c_in = rc[inside, 0], rc[inside, 1]
    want[inside] = ~near[r_in, c_in] | (costmap.log_odds()[r_in, c_in] >= 1.2)
    assert not want.all() and want[inside].any()
    assert np.array_equal(costmap.bears_out(points), want)


def test_the_chair_replans_around_an_obstacle_that_blocks_its_plan() -> None:
    occ = np.zeros((80, 160), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[:, 80] = True
    occ[8:28, 80] = False  # two doors: the short way through y = 0.9 m, the long one
    occ[52:72, 80] = False
    grid = OccupancyGrid(occ, resolution=0.05)
    blocker = Circle((4.0, 3.1), 0.45)  # sits in the upper door, on the plan
    world = World(grid, [blocker])
    sim = _sim(grid, world, "qp", (1.0, 3.1, 0.0), (7.0, 3.1), 0.01)
    ep = sim.run(0)
    assert ep.metrics["reason"] == "goal", ep.metrics
    assert sim.planner is not None and sim.planner.replans >= 1
    # the nominal plan alone stalls in front of the blocker
    nomap = _sim(grid, world, "qp-nomap", (1.0, 3.1, 0.0), (7.0, 3.1), 0.01)
    assert nomap.run(0).metrics["reason"] != "goal"


def test_without_a_path_the_decision_says_so_and_the_chair_stops_pulling() -> None:
    occ = np.zeros((60, 120), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[:, 60] = True
    occ[20:40, 60] = False  # the only door
    grid = OccupancyGrid(occ, resolution=0.05)
    world = World(grid, [Circle((3.0, 1.5), 0.6)])  # closes it
    sim = _sim(grid, world, "qp", (1.0, 1.5, 0.0), (5.0, 1.5), 0.01)
    sim.reset(0)
    for _ in range(200):
        sim.step()
        if sim.done:
            break
    assert sim.planner is not None and sim.planner.no_path
    assert sim.last_decision is not None and sim.last_decision.mode is Mode.NO_PATH
    assert np.allclose(sim.last_decision.u, 0.0)


def test_qp_reaches_the_goal_on_every_shared_map(real_map: Path) -> None:
    grid = load_map(real_map)
    rng = np.random.default_rng(zlib.crc32(real_map.parent.name.encode()))
    chair = ChairParams()
    free = np.argwhere(grid.distance_to_boxes() > chair.radius + DEFAULT_MARGIN + 0.3)
    done = 0
    while done < 4:
        a, b = grid.cell_to_world(free[rng.integers(len(free), size=2)])
        if not 3.0 < np.hypot(*(a - b)) < 8.0:
            continue
        start = (float(a[0]) - chair.d, float(a[1]), 0.0)
        try:
            sim = _sim(grid, World(grid, []), "qp", start, (float(b[0]), float(b[1])), 0.01)
        except GoalError:  # the planner does not accept the pair (another component)
            continue
        sim.duration = 80.0
        ep = sim.run(int(rng.integers(1 << 30)))
        assert ep.metrics["reason"] == "goal", (start, b, ep.metrics)
        done += 1


def test_repairing_phi_after_new_obstacles_equals_a_rebuild() -> None:
    rng = np.random.default_rng(21)
    checked = 0
    for _ in range(40):
        rows, cols = rng.integers(20, 60, 2)
        occ = rng.random((rows, cols)) < rng.uniform(0.0, 0.08)
        grid = OccupancyGrid(occ, resolution=0.1)
        free = np.argwhere(grid.distance_to_boxes() > 0.3)
        if len(free) < 2:
            continue
        goal = grid.cell_to_world(free[rng.integers(len(free))])
        nav = NavigationFunction(grid, goal, robot_radius=0.2, margin=0.02)
        extra = np.zeros_like(occ)
        r, c = rng.integers(0, rows), rng.integers(0, cols)
        extra[max(r - 2, 0) : r + 2, max(c - 2, 0) : c + 2] = True
        merged = OccupancyGrid(occ | extra, resolution=0.1)
        try:
            ref = NavigationFunction(merged, goal, robot_radius=0.2, margin=0.02)
        except GoalError:
            continue
        out = nav.with_obstacles(extra)
        np.testing.assert_array_equal(out.blocked, ref.blocked)
        np.testing.assert_array_equal(out.reachable, ref.reachable)
        np.testing.assert_allclose(
            out.values[ref.reachable], ref.values[ref.reachable], rtol=1e-9, atol=1e-9
        )
        # off the plan the field still leads out: every blocked cell descends to the goal
        assert np.all(np.isfinite(out.values))
        checked += 1
    assert checked > 20


def test_bench_replan_times_the_repair_the_rebuild_and_scipy() -> None:
    from qpshare.apps.bench.replan import bench_replan
    from qpshare.errors import MapError
    from qpshare.sim.scenarios import resolve_shared_map

    try:
        resolve_shared_map("aws_small_house/map.yaml")
    except MapError:
        pytest.skip("shared maps not available")

    result = bench_replan("aws_small_house/map.yaml", changes=1, ahead=2.0)
    assert len(result.repair_times) == len(result.rebuild_times) == len(result.scipy_times) == 1
    assert result.shadow_cells[0] > 0
    assert "repair" in result.report()


def _crossed(o: np.ndarray, e: np.ndarray, shape: tuple[int, int]) -> list[tuple[int, int]]:
    """Cells (r, c) whose open box the grid segment o→e passes through, by entry (brute force)."""
    found = []
    d = e - o
    for r in range(shape[0]):
        for c in range(shape[1]):
            lo, hi = 0.0, 1.0
            for k, (a, b) in enumerate(((c, c + 1.0), (r, r + 1.0))):
                if d[k] == 0.0:
                    if not a < o[k] < b:
                        lo, hi = 1.0, 0.0
                else:
                    t0, t1 = sorted(((a - o[k]) / d[k], (b - o[k]) / d[k]))
                    lo, hi = max(lo, t0), min(hi, t1)
            if lo < hi or (r, c) == (int(np.floor(e[1])), int(np.floor(e[0]))):
                found.append((lo, r, c))
    return [(r, c) for _, r, c in sorted(found)]


def test_the_layer_matches_a_brute_force_replay_of_random_scans() -> None:
    # independent of the kernel: cells from exact segment/box clipping, the static test over every
    # static square, evidence kept per cell in float32 with the clamps and the decay on read
    rng = np.random.default_rng(7)
    shape, res, noise = (24, 28), 0.1, 0.02
    static = rng.random(shape) < 0.06
    grid = OccupancyGrid(static, resolution=res, origin=(0.3, -0.2, 0.0))
    costmap = Costmap(grid, noise_std=noise, half_life=1.5)
    l_hit, l_miss, threshold, l_max, l_min = 0.85, 0.4, 1.2, 3.5, -2.0
    rate = np.log(2.0) / 1.5
    explain = max(3.0 * noise / res, 0.5)
    boxes = np.argwhere(static)
    evidence = np.zeros(shape, dtype=np.float32)
    stamp = np.zeros(shape)
    free = np.argwhere(~static)
    sensors = []
    for _ in range(2):  # laser and IR in one update, integrated in turn
        r0, c0 = free[rng.integers(len(free))]
        pose = (0.3 + (c0 + rng.random()) * res, -0.2 + (r0 + rng.random()) * res, 0.0)
        sensors.append((pose, rng.uniform(-np.pi, np.pi, 12), rng.uniform(0.15, 1.8, 12)))
    marked = cleared = 0
    for tick in range(60):
        t = 0.1 * tick
        scans = []
        for pose, angles, base in sensors:  # returns that repeat (with noise) build evidence
            ranges = base + rng.normal(0.0, noise, 12)
            ranges[rng.random(12) < 0.2] = np.inf
            ranges[rng.random(12) < 0.1] = -np.inf
            ranges[rng.random(12) < 0.1] = np.nan
            scans.append(Scan(angles, ranges, pose, 0.1, 1.5))
        costmap.update(scans, t)
        became_ref, left_ref, returns_ref = [], [], []
        for scan in scans:
            o = grid.world_to_grid(np.array(scan.origin[:2]))
            for a, rr in zip(scan.angles, scan.ranges, strict=True):
                if np.isnan(rr):
                    continue
                length = rr if np.isfinite(rr) else (scan.range_min if rr < 0 else scan.range_max)
                w = np.array(scan.origin[:2]) + length * np.array([np.cos(a), np.sin(a)])
                e = grid.world_to_grid(w)
                dx = np.maximum.reduce(
                    [boxes[:, 1] - e[0], 0 * boxes[:, 1], e[0] - boxes[:, 1] - 1]
                )
                dy = np.maximum.reduce(
                    [boxes[:, 0] - e[1], 0 * boxes[:, 0], e[1] - boxes[:, 0] - 1]
                )
                mark = rr != np.inf and not (np.hypot(dx, dy) <= explain).any()
                if mark:
                    returns_ref.append(w)
                end = (int(np.floor(e[1])), int(np.floor(e[0])))
                for r, c in _crossed(o, e, shape):
                    if static[r, c]:
                        continue
                    before = float(evidence[r, c])
                    if before > 0.0:
                        before *= np.exp(-rate * (t - stamp[r, c]))
                    if (r, c) == end and mark:
                        after = min(before + l_hit, l_max)
                    elif (r, c) == end and rr != np.inf:
                        after = before
                    else:
                        after = max(before - l_miss, l_min)
                    evidence[r, c], stamp[r, c] = after, t
                    if before < threshold <= after:
                        became_ref.append(r * shape[1] + c)
                    elif after < threshold <= before:
                        left_ref.append(r * shape[1] + c)
        became, left = costmap.take_changes()
        marked += len(became_ref)
        cleared += len(left_ref)
        assert became.tolist() == became_ref
        assert left.tolist() == left_ref
        np.testing.assert_array_equal(costmap.returns, np.array(returns_ref).reshape(-1, 2))
        now = np.where(evidence > 0, evidence * np.exp(-rate * (t - stamp)), evidence)
        assert np.array_equal(costmap.occupied(), now >= threshold)
    assert marked > 0 and cleared > 0  # the replay marked cells and cleared some again
    costmap.clear()
    assert not costmap.occupied().any()
    assert costmap.take_changes()[0].size == 0


def test_bench_tick_splits_the_ticks_that_replan_from_the_others() -> None:
    from qpshare.apps.bench.control import bench_tick, tick_report
    from qpshare.sim.scenarios import load_scenario

    figures = bench_tick("paper_room", runs=1)
    sim = load_scenario("paper_room").simulator()
    sim.reset(0)
    while not sim.done:
        sim.step()
    assert sim.planner is not None and sim.planner.replans > 0
    assert figures["replan ticks"] == sim.planner.replans  # counted apart, same seeded episode
    for name in ("mapping layer", "whole tick"):
        for group in ("no replan", "replan"):
            assert 0.0 < figures[f"{name} {group} p50"] <= figures[f"{name} {group} p99"]
    assert "whole tick replan" in tick_report(figures, "paper_room")


def test_the_unseen_side_of_a_sensed_body_is_presumed_where_no_beam_showed_it_free() -> None:
    """Seen from one side, a circle goes on where no beam has shown its cells free.

    Beside the circle, where the laser never looked, the rows' nearest square comes nearer the
    true surface with the presumption than without it.  The squares are, exactly, the nearest
    points of (brute force over the window) the cells the layer holds occupied and the cells
    within two cells (0.1 m) of one whose log-odds are not below 0; without the presumption, of
    the occupied ones alone.
    """
    occ = np.zeros((80, 80), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    grid = OccupancyGrid(occ, resolution=0.05)
    world = World(grid, [Circle((2.0, 2.0), 0.3)])
    laser = Laser(noise_std=0.0)
    scans = [laser.scan(world, (0.8, 2.0, 0.0), 0.05 * k) for k in range(4)]
    layers = {presume: Costmap(grid, noise_std=0.01, presume=presume) for presume in (0.1, 0.0)}
    for costmap in layers.values():
        for k, scan in enumerate(scans):
            costmap.update([scan], 0.05 * k)
    held = layers[0.1].occupied()
    assert held.any()
    log_odds = layers[0.1].log_odds()
    near = np.zeros_like(held)
    for r, c in np.argwhere(held):
        near[max(r - 2, 0) : r + 3, max(c - 2, 0) : c + 3] = True
    presumed = near & (log_odds >= 0.0) & ~occ
    reach = 0.85
    for q in ([2.0, 2.4], [2.2, 2.62], [2.0, 2.7]):
        p = np.array(q)
        with_, without = (layers[x].squares(p, reach) for x in (0.1, 0.0))
        near_with, near_without = (float(np.hypot(*(s - p).T).min()) for s in (with_, without))
        assert near_with < near_without - 0.02, (q, near_with, near_without)
        for cells, got in ((held | presumed, with_), (held, without)):
            lo = grid.cell_to_world(np.argwhere(cells)) - 0.025  # the squares' lower corners
            nearest = np.clip(p, lo, lo + 0.05)
            inside = np.hypot(*(nearest - p).T) <= reach
            want = nearest[inside]
            assert sorted(map(tuple, np.round(got, 9))) == sorted(map(tuple, np.round(want, 9)))
