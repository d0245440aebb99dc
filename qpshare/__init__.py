"""qpshare: optimization-based shared control of a robotic wheelchair."""

from qpshare.errors import GoalError, MapError, QPShareError, ScenarioError, SolverError
from qpshare.grid import OccupancyGrid, load_map
from qpshare.navigation import NavigationFunction

__all__ = [
    "GoalError",
    "MapError",
    "NavigationFunction",
    "OccupancyGrid",
    "QPShareError",
    "ScenarioError",
    "SolverError",
    "load_map",
]

__version__ = "0.1.0"
