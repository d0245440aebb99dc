"""The study's ``solvable`` column and the figures on solvable episodes."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from qpshare import GoalError
from qpshare.apps.analysis import summarise, with_solvable
from qpshare.apps.study.episodes import (
    STUDY_COORDINATORS,
    _grid,
    _static_circles,
    episode_solvable,
    plan_episode,
    solvable,
)
from qpshare.control.chair import ChairParams
from qpshare.planning.grid import OccupancyGrid
from qpshare.planning.navigation import NavigationFunction


def _planner_reaches(family: str, episode: int, unknown_open: bool = True) -> bool:
    # Reference: every cell that the circle touches becomes a solid square (more than the circle
    # covers), and the planner's own grown grid with no margin decides reachability.
    plan = plan_episode(family, episode)
    grid = _grid(family)
    rows, cols = grid.shape
    centres = grid.cell_to_world(np.indices((rows, cols)).transpose(1, 2, 0))
    occ = grid.occupied.copy()
    half = grid.resolution / 2
    for x, y, r in _static_circles(plan.spec):
        dx = np.maximum(np.abs(centres[..., 0] - x) - half, 0.0)
        dy = np.maximum(np.abs(centres[..., 1] - y) - half, 0.0)
        occ |= np.hypot(dx, dy) < r
    truth = OccupancyGrid(
        occ, resolution=grid.resolution, origin=grid.origin, unknown=grid.unknown & ~occ
    )
    try:
        nav = NavigationFunction(
            truth,
            plan.spec["goal"],
            robot_radius=ChairParams().radius,
            unknown_as_obstacle=not unknown_open,
        )
    except GoalError:
        return False
    return bool(nav.is_reachable(plan.path[0]))


@pytest.mark.parametrize("family", ["room", "corridor"])
def test_solvable_agrees_with_the_planner_on_the_rasterised_world(family: str) -> None:
    ours = [episode_solvable(family, e) for e in range(10)]
    assert ours == [_planner_reaches(family, e) for e in range(10)]
    assert any(ours) and not all(ours)  # both kinds occur, so the comparison means something


def test_unknown_cells_are_open_in_the_true_world_and_walls_to_what_the_map_knows() -> None:
    # Willow's episodes 2 and 4 pass a circle only through cells the map marks unknown.
    for e in range(5):
        for unknown_open in (True, False):
            ours = episode_solvable("willow", e, 0, unknown_open)
            assert ours == _planner_reaches("willow", e, unknown_open), (e, unknown_open)
    assert episode_solvable("willow", 2) and not episode_solvable("willow", 2, 0, False)


def test_solvable_follows_the_width_of_the_passage() -> None:
    # The corridor's doorway spans y = 2.45..3.35 m, 0.9 m: the decision gives away at most
    # 2.5 cm of half-width, so a disc of 0.42 m radius passes and one of 0.451 m does not.
    plan = plan_episode("corridor", 2)
    start, goal = plan.path[0], plan.spec["goal"]
    assert solvable("corridor", start, goal, [], 0.42)
    assert not solvable("corridor", start, goal, [], 0.451)
    # A circle on the start closes it.
    assert not solvable("corridor", start, goal, [(start[0], start[1], 0.1)], 0.35)


def test_summary_counts_the_solvable_episodes_on_their_own() -> None:
    rows = []
    for e, (solv, reached) in enumerate([(True, True), (True, False), (False, False)]):
        rows.append(
            {
                "family": "room",
                "episode": e,
                "coordinator": "qp",
                "reached": reached,
                "failed": False,
                "collided": False,
                "stalled": not reached,
                "time": 10.0,
                "min_clearance": 0.1,
                "mean_deviation": 0.0,
                "violated_ticks": 0,
                "ticks": 10,
                "solve_time_median": 1e-5,
                "solvable": solv,
            }
        )
    s = summarise(pd.DataFrame(rows)).iloc[0]
    assert s["episodes"] == 3 and s["solvable_runs"] == 2
    assert s["success"] == pytest.approx(1 / 3) and s["success_solv"] == pytest.approx(0.5)
    assert s["stalled_solv"] == pytest.approx(0.5)


def test_with_solvable_marks_every_run_of_an_episode_alike() -> None:
    df = pd.DataFrame({"family": ["room"] * 4, "episode": [3, 3, 4, 4]})
    out = with_solvable(df)
    assert (
        list(out["solvable"])
        == [episode_solvable("room", 3)] * 2 + [episode_solvable("room", 4)] * 2
    )


def test_the_study_runs_the_old_variants_and_the_map_aware_ones() -> None:
    assert STUDY_COORDINATORS[:4] == ("paper", "qp-paper", "qp-limits", "qp-barrier")
    assert {"qp", "paper+map", "qp-nomap"} <= set(STUDY_COORDINATORS)


@pytest.mark.parametrize(("family", "episode"), [("room", 0), ("room", 5), ("corridor", 10)])
def test_route_length_lies_between_the_straight_line_and_an_8_connected_path(
    family: str, episode: int
) -> None:
    """The disc's shortest way, checked against two bounds computed without fast marching.

    Below: the straight line from start to goal.  Above: Dijkstra over the same free cells with
    8-connected steps (scipy's csgraph), which can only be longer than the true shortest way,
    plus a cell at each end for where start and goal sit in their cells.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    from qpshare.apps.study.episodes import _free_fine, episode_route_length

    plan = plan_episode(family, episode)
    assert episode_solvable(family, episode)
    start, goal = np.asarray(plan.path[0]), np.asarray(plan.spec["goal"])
    circles = _static_circles(plan.spec)
    ways = _free_fine(family, plan.path[0], plan.spec["goal"], circles, ChairParams().radius, True)
    assert ways is not None
    fine, free, a, b = ways
    rows, cols = free.shape
    index = np.full(free.shape, -1)
    index[free] = np.arange(int(free.sum()))
    src, dst, w = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        r0, r1 = max(0, -dr), rows - max(0, dr)
        c0, c1 = max(0, -dc), cols - max(0, dc)
        here, there = index[r0:r1, c0:c1], index[r0 + dr : r1 + dr, c0 + dc : c1 + dc]
        both = (here >= 0) & (there >= 0)
        src.append(here[both])
        dst.append(there[both])
        w.append(np.full(int(both.sum()), fine.resolution * float(np.hypot(dr, dc))))
    n = int(free.sum())
    graph = coo_matrix((np.concatenate(w), (np.concatenate(src), np.concatenate(dst))), (n, n))
    upper = float(dijkstra(graph, directed=False, indices=index[a])[index[b]])
    length = episode_route_length(family, episode)
    assert float(np.hypot(*(goal - start))) - 1e-9 <= length <= upper + 2 * fine.resolution


def test_in_time_compares_the_route_with_the_duration_at_full_speed() -> None:
    df = pd.DataFrame(
        {
            "family": ["room", "mit31", "mit31"],
            "episode": [0, 14, 29],
            "coordinator": ["qp"] * 3,
            "reached": [True, False, False],
        }
    )
    from qpshare.apps.study.episodes import episode_route_length

    out = with_solvable(df, in_time=True)
    v_max = ChairParams().v_max
    for _, row in out.iterrows():
        plan = plan_episode(row["family"], row["episode"])
        need = episode_route_length(row["family"], row["episode"]) / v_max
        assert row["in_time"] == (need <= plan.spec["duration"])
        assert row["solvable_in_time"] == (row["in_time"] and row["solvable"])
    assert not out["in_time"].iloc[1]  # mit31 14: a 57 m way round the circles in 48 s
