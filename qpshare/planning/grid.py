"""Occupancy grids: cells, resolution, origin, world <-> cell, ROS ``map_server`` I/O, inflation.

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
from typing import Any

import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray
from PIL import Image, UnidentifiedImageError

from qpshare.errors import MapError
from qpshare.planning import _edt

__all__ = ["OccupancyGrid", "classify_pixels", "load_map"]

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


def classify_pixels(
    pixels: NDArray[np.uint8],
    *,
    has_alpha: bool,
    negate: bool,
    occupied_thresh: float,
    free_thresh: float,
    mode: str,
) -> NDArray[np.int16]:
    """Classify image pixels as ROS1 ``map_server`` (``image_loader.cpp``) does.

    Each pixel's channels are averaged (in trinary mode, or for an image without alpha, over all
    channels including alpha; otherwise over the colour channels), inverted when ``negate``, and
    turned into ``occ = (255 - avg) / 255``.  Then ``occ > occupied_thresh`` gives 100,
    ``occ < free_thresh`` gives 0, and otherwise trinary mode (or a pixel whose alpha is below 1)
    gives -1 and scale mode gives ``1 + 98 (occ - free) / (occupied - free)``.  Raw mode keeps the
    (negated) average.

    Args:
        pixels: Array (rows, cols, channels) of 8-bit values in image order.
        has_alpha: The last channel is alpha.
        negate: Swap the meaning of black and white.
        occupied_thresh: Occupancy probability above which a pixel is occupied.
        free_thresh: Occupancy probability below which a pixel is free.
        mode: ``"trinary"``, ``"scale"`` or ``"raw"``.

    Returns:
        Array (rows, cols) of ROS occupancy values in image order: -1 unknown, 0..100
        occupancy; in raw mode the value 0..255 itself.
    """
    n_channels = pixels.shape[2]
    avg_channels = n_channels if (mode == "trinary" or not has_alpha) else n_channels - 1
    color_avg = pixels[..., :avg_channels].astype(np.float64).sum(axis=2) / avg_channels
    alpha = (
        np.ones(pixels.shape[:2])
        if n_channels == 1
        else pixels[..., n_channels - 1].astype(np.float64)
    )
    if negate:
        color_avg = 255.0 - color_avg
    if mode == "raw":
        raw: NDArray[np.int16] = color_avg.astype(np.int16)
        return raw
    occ = (255.0 - color_avg) / 255.0
    ratio = (occ - free_thresh) / (occupied_thresh - free_thresh)
    scaled = (1.0 + 98.0 * ratio).astype(np.int16)
    values = np.where(mode == "trinary", -1, np.where(alpha < 1.0, -1, scaled))
    values = np.where(occ < free_thresh, 0, values)
    values = np.where(occ > occupied_thresh, 100, values)
    out: NDArray[np.int16] = values.astype(np.int16)
    return out


def _field(meta: dict[str, Any], name: str, where: Path, default: Any = None) -> Any:
    if name in meta:
        return meta[name]
    if default is None:
        raise MapError(f"{where}: missing field '{name}'")
    return default


def _number(value: Any, name: str, where: Path) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise MapError(f"{where}: field '{name}' must be a number, got {value!r}")
    out = float(value)
    if not math.isfinite(out):
        raise MapError(f"{where}: field '{name}' must be finite, got {value!r}")
    return out


def _read_pixels(image_path: Path, where: Path) -> tuple[NDArray[np.uint8], bool]:
    if not image_path.is_file():
        raise MapError(f"{where}: field 'image': file not found: {image_path}")
    try:
        with Image.open(image_path) as opened:
            opened.load()
            img: Image.Image = opened
            if img.mode.startswith("I"):
                # 16- and 32-bit grey: keep the high byte, as an 8-bit loader would see it.
                wide = np.asarray(img).astype(np.int64)
                shift = 8 if img.mode.startswith("I;16") or int(wide.max(initial=0)) < 65536 else 24
                img = Image.fromarray(np.clip(wide >> shift, 0, 255).astype(np.uint8))
            elif img.mode == "P":
                img = img.convert("RGBA" if "transparency" in img.info else "RGB")
            elif img.mode not in ("L", "LA", "RGB", "RGBA"):
                img = img.convert("RGBA" if "A" in img.mode else "L" if img.mode == "1" else "RGB")
            has_alpha = img.mode in ("LA", "RGBA")
            arr = np.asarray(img, dtype=np.uint8)
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as exc:
        raise MapError(f"{where}: field 'image': cannot read {image_path}: {exc}") from exc
    if arr.ndim == 2:
        arr = arr[:, :, None]
    return arr, has_alpha


def load_map(path: str | Path) -> OccupancyGrid:
    """Load a ROS ``map_server`` map: a YAML file and the PGM or PNG image it names.

    Fields: ``image`` (relative to the YAML file or absolute), ``resolution`` [m/cell],
    ``origin`` [x, y, yaw], ``occupied_thresh``, ``free_thresh``, and optionally ``negate``
    (default 0) and ``mode`` (``trinary`` by default, ``scale`` or ``raw``).  Pixels are
    classified as :func:`classify_pixels` describes; a value of 100 is occupied, -1 unknown, and
    anything else free.  In raw mode, values above ``occupied_thresh * 100`` are occupied and values
    outside 0..100 unknown (the ROS 2 reading of raw maps).

    Args:
        path: Path of the YAML file.

    Returns:
        The grid, with image rows flipped so that row 0 is at the origin.

    Raises:
        MapError: The file is missing or not YAML, a field is missing or invalid, or the image
            cannot be read.  The message names the file and the field.
    """
    where = Path(path)
    if not where.is_file():
        raise MapError(f"{where}: map file not found")
    try:
        meta = yaml.safe_load(where.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise MapError(f"{where}: not a valid YAML file: {exc}") from exc
    if not isinstance(meta, dict):
        raise MapError(f"{where}: expected a YAML mapping of map_server fields")

    image_name = _field(meta, "image", where)
    if not isinstance(image_name, str) or not image_name:
        raise MapError(f"{where}: field 'image' must be a file name, got {image_name!r}")
    resolution = _number(_field(meta, "resolution", where), "resolution", where)
    if resolution <= 0.0:
        raise MapError(f"{where}: field 'resolution' must be positive, got {resolution}")
    origin = _field(meta, "origin", where)
    if not isinstance(origin, list | tuple) or len(origin) != 3:
        raise MapError(f"{where}: field 'origin' must be [x, y, yaw], got {origin!r}")
    origin_xyz = tuple(_number(v, "origin", where) for v in origin)
    occ_th = _number(_field(meta, "occupied_thresh", where), "occupied_thresh", where)
    free_th = _number(_field(meta, "free_thresh", where), "free_thresh", where)
    if not 0.0 <= free_th < occ_th <= 1.0:
        raise MapError(
            f"{where}: fields 'free_thresh' ({free_th}) and 'occupied_thresh' ({occ_th}) must "
            "satisfy 0 <= free_thresh < occupied_thresh <= 1"
        )
    negate = _field(meta, "negate", where, default=0)
    if isinstance(negate, bool):
        negate = int(negate)
    if negate not in (0, 1):
        raise MapError(f"{where}: field 'negate' must be 0 or 1, got {negate!r}")
    mode = _field(meta, "mode", where, default="trinary")
    if not isinstance(mode, str) or mode.lower() not in _MODES:
        raise MapError(f"{where}: field 'mode' must be one of {_MODES}, got {mode!r}")
    mode = mode.lower()

    image_path = Path(image_name)
    if not image_path.is_absolute():
        image_path = where.parent / image_path
    pixels, has_alpha = _read_pixels(image_path, where)
    values = classify_pixels(
        pixels,
        has_alpha=has_alpha,
        negate=bool(negate),
        occupied_thresh=occ_th,
        free_thresh=free_th,
        mode=mode,
    )[::-1]
    if mode == "raw":
        unknown = (values < 0) | (values > 100)
        occupied = ~unknown & (values > occ_th * 100.0)
    else:
        unknown = values == -1
        occupied = values == 100
    return OccupancyGrid(
        np.ascontiguousarray(occupied),
        resolution=resolution,
        origin=(origin_xyz[0], origin_xyz[1], origin_xyz[2]),
        unknown=np.ascontiguousarray(unknown),
    )
