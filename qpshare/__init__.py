"""qpshare: optimization-based shared control of a robotic wheelchair."""

from qpshare.builtin_maps import builtin_map
from qpshare.coordinators import PaperCoordinator, QPCoordinator
from qpshare.errors import GoalError, MapError, QPShareError, ScenarioError, SolverError
from qpshare.grid import OccupancyGrid, load_map
from qpshare.navigation import NavigationFunction
from qpshare.robot import ChairParams
from qpshare.sim import Episode, Simulator
from qpshare.tick import Decision, Mode, Tick, build_tick
from qpshare.world import World

__all__ = [
    "ChairParams",
    "Decision",
    "Episode",
    "GoalError",
    "MapError",
    "Mode",
    "NavigationFunction",
    "OccupancyGrid",
    "PaperCoordinator",
    "QPCoordinator",
    "QPShareError",
    "ScenarioError",
    "Simulator",
    "SolverError",
    "Tick",
    "World",
    "build_tick",
    "builtin_map",
    "load_map",
]

__version__ = "0.1.0"
