"""Built-in maps, drawn from rectangles so that the main job needs no files.

``paper_room`` is a room like the one of the paper's Fig. 7: about 10 x 8 m at 5 cm, outer
walls, a partition with a doorway, tables and a desk.  ``corridor_doorway`` is a corridor that
ends in a doorway about 0.9 m wide, the tightest passage a power wheelchair is expected to take.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np

from qpshare.errors import MapError
from qpshare.planning.grid import OccupancyGrid

__all__ = ["BUILTIN_MAPS", "builtin_map", "rectangles_grid"]

Rect = tuple[float, float, float, float]


def rectangles_grid(
    width: float, height: float, rects: Iterable[Rect], resolution: float = 0.05
) -> OccupancyGrid:
    """A grid with its origin at (0, 0) whose occupied cells are those whose centre lies in a box.

    Args:
        width: Extent along x [m].
        height: Extent along y [m].
        rects: Boxes (x_min, y_min, x_max, y_max) [m].
        resolution: Cell size [m].

    Returns:
        The grid.
    """
    cols = round(width / resolution)
    rows = round(height / resolution)
    xs = (np.arange(cols) + 0.5) * resolution
    ys = (np.arange(rows) + 0.5) * resolution
    occ = np.zeros((rows, cols), dtype=bool)
    for x0, y0, x1, y1 in rects:
        occ[np.ix_((ys >= y0) & (ys <= y1), (xs >= x0) & (xs <= x1))] = True
    return OccupancyGrid(occ, resolution=resolution, origin=(0.0, 0.0, 0.0))


def _walls(width: float, height: float, t: float) -> list[Rect]:
    return [
        (0, 0, width, t),
        (0, height - t, width, height),
        (0, 0, t, height),
        (width - t, 0, width, height),
    ]


def paper_room(resolution: float = 0.05) -> OccupancyGrid:
    """A 10 x 8 m room like the paper's Fig. 7.

    A partition at x = 6.5 m with a 1.0 m doorway at y = 5.6..6.6 m splits it into a large room
    with three tables and a small one with a table and a desk.

    Args:
        resolution: Cell size [m].

    Returns:
        The grid, origin at (0, 0).
    """
    t = 0.15
    rects = [
        *_walls(10.0, 8.0, t),
        (6.45, 0.0, 6.6, 5.6),
        (6.45, 6.6, 6.6, 8.0),
        (1.5, 1.2, 3.0, 2.2),
        (1.5, 5.2, 3.0, 6.2),
        (3.9, 3.1, 4.9, 4.5),
        (7.5, 1.0, 9.0, 2.0),
        (9.0, 4.2, 9.85, 6.2),
    ]
    return rectangles_grid(10.0, 8.0, rects, resolution)


def corridor_doorway(resolution: float = 0.05) -> OccupancyGrid:
    """A 1.8 m wide corridor, 8 m long, ending in a 0.9 m doorway into a 4 x 4 m room.

    Args:
        resolution: Cell size [m].

    Returns:
        The grid, origin at (0, 0).
    """
    t = 0.15
    rects = [
        *_walls(12.0, 6.0, t),
        (0.0, 0.0, 8.0, 2.0),
        (0.0, 3.8, 8.0, 6.0),
        (8.0, 0.0, 8.15, 2.45),
        (8.0, 3.35, 8.15, 6.0),
    ]
    return rectangles_grid(12.0, 6.0, rects, resolution)


BUILTIN_MAPS: dict[str, Callable[[], OccupancyGrid]] = {
    "paper_room": paper_room,
    "corridor_doorway": corridor_doorway,
}


def builtin_map(name: str) -> OccupancyGrid:
    """A built-in map by name.

    Args:
        name: One of :data:`BUILTIN_MAPS`.

    Returns:
        The grid.

    Raises:
        MapError: No built-in map has that name.
    """
    try:
        return BUILTIN_MAPS[name]()
    except KeyError:
        raise MapError(f"no built-in map '{name}'; choose one of {sorted(BUILTIN_MAPS)}") from None
