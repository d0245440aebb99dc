"""qpshare: optimization-based shared control of a robotic wheelchair.

The package is grouped by layer (see the README's "What is inside"):

- :mod:`qpshare.control`: what runs on the chair each tick (tick, rows, coordinators, solvers).
- :mod:`qpshare.planning`: occupancy grids, map files and the navigation function.
- :mod:`qpshare.sim`: the simulated world, sensors, users, simulator and scenarios.
- :mod:`qpshare.apps`: the command line, the study, its analysis, figures and benchmarks.

The names below are re-exported lazily, so ``import qpshare.control`` loads the control layer
alone.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from qpshare._exports import lazy_exports

__version__ = "0.1.0"

_NAMES = {
    "ChairParams": "qpshare.control.chair",
    "Decision": "qpshare.control.tick",
    "Episode": "qpshare.sim.episode",
    "GoalError": "qpshare.errors",
    "InputError": "qpshare.errors",
    "MapError": "qpshare.errors",
    "Mode": "qpshare.control.tick",
    "NavigationFunction": "qpshare.planning.navigation",
    "OccupancyGrid": "qpshare.planning.grid",
    "PaperCoordinator": "qpshare.control.coordinators",
    "QPCoordinator": "qpshare.control.coordinators",
    "QPShareError": "qpshare.errors",
    "RecordingError": "qpshare.errors",
    "Scan": "qpshare.control.scan",
    "ScenarioError": "qpshare.errors",
    "Simulator": "qpshare.sim.simulator",
    "SolverError": "qpshare.errors",
    "Tick": "qpshare.control.tick",
    "World": "qpshare.sim.world",
    "build_tick": "qpshare.control.builder",
    "builtin_map": "qpshare.planning.builtin_maps",
    "load_map": "qpshare.planning.mapfile",
    "load_scenario": "qpshare.sim.scenarios",
}

__all__ = [
    "ChairParams",
    "Decision",
    "Episode",
    "GoalError",
    "InputError",
    "MapError",
    "Mode",
    "NavigationFunction",
    "OccupancyGrid",
    "PaperCoordinator",
    "QPCoordinator",
    "QPShareError",
    "RecordingError",
    "Scan",
    "ScenarioError",
    "Simulator",
    "SolverError",
    "Tick",
    "World",
    "build_tick",
    "builtin_map",
    "load_map",
    "load_scenario",
]

__getattr__, __dir__ = lazy_exports(__name__, _NAMES)

if TYPE_CHECKING:
    from qpshare.control.builder import build_tick
    from qpshare.control.chair import ChairParams
    from qpshare.control.coordinators import PaperCoordinator, QPCoordinator
    from qpshare.control.scan import Scan
    from qpshare.control.tick import Decision, Mode, Tick
    from qpshare.errors import (
        GoalError,
        InputError,
        MapError,
        QPShareError,
        RecordingError,
        ScenarioError,
        SolverError,
    )
    from qpshare.planning.builtin_maps import builtin_map
    from qpshare.planning.grid import OccupancyGrid
    from qpshare.planning.mapfile import load_map
    from qpshare.planning.navigation import NavigationFunction
    from qpshare.sim.episode import Episode
    from qpshare.sim.scenarios import load_scenario
    from qpshare.sim.simulator import Simulator
    from qpshare.sim.world import World
