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
