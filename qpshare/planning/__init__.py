"""The deliberative layer: grids and maps, the navigation function, mapping and replanning.

Occupancy grids and map files, the navigation function, built-in maps, the mapping layer
(:class:`Costmap`) and replanning (:class:`Replanner`).  Nothing here imports the simulator, the
applications or matplotlib.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from qpshare._exports import lazy_exports

_NAMES = {
    "builtin_map": ".builtin_maps",
    "BUILTIN_MAPS": ".builtin_maps",
    "classify_pixels": ".mapfile",
    "Costmap": ".costmap",
    "DEFAULT_MARGIN": ".navigation",
    "Replanner": ".replan",
    "load_map": ".mapfile",
    "NavigationFunction": ".navigation",
    "OccupancyGrid": ".grid",
    "rectangles_grid": ".builtin_maps",
}

__all__ = [
    "BUILTIN_MAPS",
    "DEFAULT_MARGIN",
    "Costmap",
    "NavigationFunction",
    "OccupancyGrid",
    "Replanner",
    "builtin_map",
    "classify_pixels",
    "load_map",
    "rectangles_grid",
]
__getattr__, __dir__ = lazy_exports(__name__, _NAMES)

if TYPE_CHECKING:
    from qpshare.planning.builtin_maps import BUILTIN_MAPS, builtin_map, rectangles_grid
    from qpshare.planning.costmap import Costmap
    from qpshare.planning.grid import OccupancyGrid
    from qpshare.planning.mapfile import classify_pixels, load_map
    from qpshare.planning.navigation import DEFAULT_MARGIN, NavigationFunction
    from qpshare.planning.replan import Replanner
