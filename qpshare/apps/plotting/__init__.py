"""Figures.

The only package of qpshare that imports matplotlib, with the non-interactive Agg backend so that
figures render on machines without a display.
"""

import matplotlib

matplotlib.use("Agg")

from qpshare.apps.plotting.animation import WRITERS, animate_run, animation_writer
from qpshare.apps.plotting.maps import (
    draw_map,
    draw_navigation_function,
    navigation_figure,
    save_figure,
    world_extent,
)
from qpshare.apps.plotting.replay import replay_figure
from qpshare.apps.plotting.runs import (
    MODE_COLOURS,
    behaviour_figure,
    draw_obstacles,
    draw_path_by_mode,
    group_scenario_figure,
    trajectory_figure,
)
from qpshare.apps.plotting.study import study_figures
from qpshare.apps.plotting.velocity import draw_velocity_space

__all__ = [
    "MODE_COLOURS",
    "WRITERS",
    "animate_run",
    "animation_writer",
    "behaviour_figure",
    "draw_map",
    "draw_navigation_function",
    "draw_obstacles",
    "draw_path_by_mode",
    "draw_velocity_space",
    "group_scenario_figure",
    "navigation_figure",
    "replay_figure",
    "save_figure",
    "study_figures",
    "trajectory_figure",
    "world_extent",
]
