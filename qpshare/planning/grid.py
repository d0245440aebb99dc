"""Occupancy grids: cells, resolution, origin, world <-> cell, inflation, saving as a ROS map.

Reading a ROS ``map_server`` map is :mod:`qpshare.planning.mapfile`.

Arrays are indexed ``[row, col]`` with row 0 at the map origin, which is the *bottom* row of a
ROS map image (image rows are flipped on load and on save).  A cell ``(r, c)`` covers the
square whose lower-left corner, in the grid frame, is ``(c, r) * resolution``; its centre is at
``(c + 0.5, r + 0.5) * resolution``.  The grid frame is placed in the world by ``origin = (x, y,
yaw)``: the world coordinates of the lower-left corner of cell ``(0, 0)`` and the rotation of the
grid frame [rad].
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray
from PIL import Image

from qpshare.errors import MapError
from qpshare.planning import _edt

__all__ = ["OccupancyGrid"]

_MODES = ("trinary", "scale", "raw")


class OccupancyGrid:
    """A 2-D occupancy grid placed in the world.

    Args:
        occupied: Boolean array ``[row, col]``, True where a cell is an obstacle.
        resolution: Cell edge length [m]; finite and positive.
        origin: World pose ``(x [m], y [m], yaw [rad])`` of the lower-left corner of cell (0, 0).
        unknown: Boolean array of the same shape, True where occupancy is unknown; None for
            none.  A cell may not be both occupied and unknown.

    Raises:
        MapError: An array is not 2-D boolean, the shapes differ, or resolution or origin are
            not finite numbers.
    """

    def __init__(
        self,
        occupied: ArrayLike,
        *,
        resolution: float,
        origin: tuple[float, float, float] | ArrayLike = (0.0, 0.0, 0.0),
        unknown: ArrayLike | None = None,
    ) -> None:
        occ = np.asarray(occupied)
        if occ.ndim != 2 or occ.shape[0] == 0 or occ.shape[1] == 0:
            raise MapError(f"occupied: expected a non-empty 2-D array, got shape {occ.shape}")
        if occ.dtype != np.bool_:
            raise MapError(f"occupied: expected a boolean array, got dtype {occ.dtype}")
        if unknown is None:
            unk = np.zeros(occ.shape, dtype=bool)
        else:
            unk = np.asarray(unknown)
            if unk.shape != occ.shape or unk.dtype != np.bool_:
                raise MapError(
                    f"unknown: expected a boolean array of shape {occ.shape}, "
                    f"got {unk.dtype} {unk.shape}"
                )
            if np.any(unk & occ):
                raise MapError("unknown: a cell cannot be both occupied and unknown")
        try:
            res = float(resolution)
        except (TypeError, ValueError) as exc:
            raise MapError(f"resolution: expected a number, got {resolution!r}") from exc
        if not math.isfinite(res) or res <= 0.0:
            raise MapError(f"resolution: expected a finite positive number [m], got {res}")
        org = np.asarray(origin, dtype=float).reshape(-1)
        if org.shape != (3,) or not np.all(np.isfinite(org)):
            raise MapError(f"origin: expected three finite numbers (x, y, yaw), got {origin!r}")
        self._occupied = occ.copy()
        self._occupied.setflags(write=False)
        self._unknown = unk.copy()
        self._unknown.setflags(write=False)
        self._resolution = res
        self._origin = (float(org[0]), float(org[1]), float(org[2]))

    @property
    def occupied(self) -> NDArray[np.bool_]:
        """Read-only boolean array ``[row, col]``: True where a cell is an obstacle."""
        return self._occupied

    @property
    def unknown(self) -> NDArray[np.bool_]:
        """Read-only boolean array ``[row, col]``: True where occupancy is unknown."""
        return self._unknown

    @property
    def free(self) -> NDArray[np.bool_]:
        """Boolean array ``[row, col]``: True where a cell is known to be free."""
        return ~(self._occupied | self._unknown)

    @property
    def resolution(self) -> float:
        """Cell edge length [m]."""
        return self._resolution

    @property
    def origin(self) -> tuple[float, float, float]:
        """World pose (x [m], y [m], yaw [rad]) of the lower-left corner of cell (0, 0)."""
        return self._origin

    @property
    def shape(self) -> tuple[int, int]:
        """Grid shape (rows, cols)."""
        return (int(self._occupied.shape[0]), int(self._occupied.shape[1]))

    @property
    def size(self) -> tuple[float, float]:
        """Grid extent (width along the grid x axis [m], height along the grid y axis [m])."""
        return (self.shape[1] * self._resolution, self.shape[0] * self._resolution)

    def blocked(self, unknown_as_obstacle: bool = True) -> NDArray[np.bool_]:
        """Cells a planner must avoid.

        Args:
            unknown_as_obstacle: Count unknown cells as obstacles.

        Returns:
            Boolean array ``[row, col]``.
        """
        if unknown_as_obstacle:
            return self._occupied | self._unknown
        return self._occupied.copy()

    def _rotation(self) -> tuple[float, float]:
        return math.cos(self._origin[2]), math.sin(self._origin[2])

    def world_to_grid(self, points: ArrayLike) -> NDArray[np.float64]:
        """Continuous grid coordinates of world points.

        Args:
            points: World points (..., 2) as (x, y) [m].

        Returns:
            Array (..., 2) of (col, row) in cells, so that cell (r, c) spans [c, c+1) x [r, r+1).
        """
        p = np.asarray(points, dtype=float)
        c, s = self._rotation()
        dx = p[..., 0] - self._origin[0]
        dy = p[..., 1] - self._origin[1]
        gx = (c * dx + s * dy) / self._resolution
        gy = (-s * dx + c * dy) / self._resolution
        return np.stack([gx, gy], axis=-1)

    def point_to_grid(self, x: float, y: float) -> tuple[float, float]:
        """:meth:`world_to_grid` of one point, without arrays (for per-tick code).

        Args:
            x: World x [m].
            y: World y [m].

        Returns:
            (col, row) grid coordinates [cells].
        """
        c, s = self._rotation()
        dx = x - self._origin[0]
        dy = y - self._origin[1]
        return (c * dx + s * dy) / self._resolution, (-s * dx + c * dy) / self._resolution

    def grid_to_world(self, grid_points: ArrayLike) -> NDArray[np.float64]:
        """World points of continuous grid coordinates; the inverse of :meth:`world_to_grid`.

        Args:
            grid_points: Array (..., 2) of (col, row) in cells.

        Returns:
            World points (..., 2) as (x, y) [m].
        """
        g = np.asarray(grid_points, dtype=float) * self._resolution
        c, s = self._rotation()
        x = self._origin[0] + c * g[..., 0] - s * g[..., 1]
        y = self._origin[1] + s * g[..., 0] + c * g[..., 1]
        return np.stack([x, y], axis=-1)

    def world_to_cell(self, points: ArrayLike) -> NDArray[np.int64]:
        """Cells that contain world points.

        Args:
            points: World points (..., 2) as (x, y) [m].

        Returns:
            Integer array (..., 2) of (row, col); a point outside the map gives a cell outside
            ``[0, rows) x [0, cols)`` (see :meth:`contains`).
        """
        g = np.floor(self.world_to_grid(points)).astype(np.int64)
        return g[..., ::-1].copy()

    def cell_to_world(self, cells: ArrayLike) -> NDArray[np.float64]:
        """World coordinates of cell centres.

        Args:
            cells: Integer array (..., 2) of (row, col).

        Returns:
            World points (..., 2) as (x, y) [m].
        """
        rc = np.asarray(cells, dtype=float)
        return self.grid_to_world(rc[..., ::-1] + 0.5)

    def contains(self, cells: ArrayLike) -> NDArray[np.bool_]:
        """Whether cells lie inside the grid.

        Args:
            cells: Integer array (..., 2) of (row, col).

        Returns:
            Boolean array (...).
        """
        rc = np.asarray(cells)
        rows, cols = self.shape
        return (rc[..., 0] >= 0) & (rc[..., 0] < rows) & (rc[..., 1] >= 0) & (rc[..., 1] < cols)

    def distance_to_obstacles(self, unknown_as_obstacle: bool = True) -> NDArray[np.float64]:
        """Euclidean distance from every cell centre to the nearest obstacle cell centre [m].

        Args:
            unknown_as_obstacle: Count unknown cells as obstacles.

        Returns:
            Float array ``[row, col]``: 0 on obstacle cells, ``inf`` everywhere when the grid has
            no obstacle.
        """
        sq = _edt.squared_edt(self.blocked(unknown_as_obstacle))
        return np.sqrt(sq) * self._resolution

    def distance_to_boxes(self, unknown_as_obstacle: bool = True) -> NDArray[np.float64]:
        """Exact distance from every cell centre to the nearest point of an obstacle cell [m].

        An obstacle cell is its whole square, as the world treats it; the distance is measured to
        the square's nearest edge or corner, not to its centre.

        Args:
            unknown_as_obstacle: Count unknown cells as obstacles.

        Returns:
            Float array ``[row, col]``: 0 on obstacle cells, ``inf`` everywhere when the grid has
            no obstacle.
        """
        sq = _edt.squared_box_edt(self.blocked(unknown_as_obstacle))
        return np.sqrt(sq) * self._resolution

    def inflate(self, radius: float, unknown_as_obstacle: bool = True) -> OccupancyGrid:
        """Grow the obstacles by a radius (Euclidean, between cell centres).

        A cell becomes occupied when its centre lies within ``radius`` of the centre of an
        obstacle cell.

        Args:
            radius: Growth radius [m]; finite and non-negative.
            unknown_as_obstacle: Grow unknown cells as well as occupied ones.

        Returns:
            A new grid; cells that became occupied are no longer unknown.

        Raises:
            MapError: radius is negative or not finite.
        """
        r = float(radius)
        if not math.isfinite(r) or r < 0.0:
            raise MapError(f"radius: expected a finite non-negative number [m], got {radius!r}")
        dist = self.distance_to_obstacles(unknown_as_obstacle)
        grown = (dist <= r + 1e-9 * self._resolution) | self._occupied
        return OccupancyGrid(
            grown, resolution=self._resolution, origin=self._origin, unknown=self._unknown & ~grown
        )

    def save(self, path: str | Path) -> Path:
        """Write the grid as a ROS ``map_server`` YAML file and a trinary PGM image beside it.

        Occupied cells are written as 0, free as 254 and unknown as 205 (the values of
        ``map_saver``), so :func:`load_map` gives back the same ``occupied`` and ``unknown``.

        Args:
            path: Path of the YAML file; the image gets the same stem and ``.pgm``.

        Returns:
            The path of the YAML file.
        """
        yaml_path = Path(path)
        image_path = yaml_path.with_suffix(".pgm")
        pixels = np.full(self.shape, 254, dtype=np.uint8)
        pixels[self._unknown] = 205
        pixels[self._occupied] = 0
        Image.fromarray(pixels[::-1]).save(image_path)
        meta = {
            "image": image_path.name,
            "mode": "trinary",
            "resolution": self._resolution,
            "origin": list(self._origin),
            "negate": 0,
            "occupied_thresh": 0.65,
            "free_thresh": 0.196,
        }
        yaml_path.write_text(yaml.safe_dump(meta, sort_keys=False))
        return yaml_path

    def __repr__(self) -> str:
        rows, cols = self.shape
        return (
            f"OccupancyGrid({rows}x{cols} cells at {self._resolution} m, origin={self._origin}, "
            f"{int(self._occupied.sum())} occupied, {int(self._unknown.sum())} unknown)"
        )
