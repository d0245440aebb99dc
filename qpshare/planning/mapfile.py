"""ROS ``map_server`` map files: the YAML and the PGM or PNG image it names, read as ROS reads them.

:func:`load_map` classifies the pixels as ROS1's ``map_server`` does (:func:`classify_pixels`)
and gives an :class:`~qpshare.planning.grid.OccupancyGrid`; every problem is a one-line
:class:`~qpshare.errors.MapError` naming the file and the field.
"""

from __future__ import annotations

import difflib
import math
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from qpshare.errors import MapError, one_line
from qpshare.planning._image import (
    MAX_CELLS,
    MAX_ORIGIN,
    MAX_RESOLUTION,
    MIN_RESOLUTION,
    read_pixels,
)

__all__ = [
    "MAX_CELLS",
    "MAX_ORIGIN",
    "MAX_RESOLUTION",
    "MIN_RESOLUTION",
    "OccupancyGrid",
    "classify_pixels",
    "load_map",
]

from qpshare.planning.grid import _MODES, OccupancyGrid

__all__ = [
    "MAP_FIELDS",
    "MAX_CELLS",
    "MAX_ORIGIN",
    "MAX_RESOLUTION",
    "MIN_RESOLUTION",
    "classify_pixels",
    "load_map",
]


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
        unknown = [str(k) for k in meta if str(k) not in MAP_FIELDS]
        close = difflib.get_close_matches(name, unknown, n=1)
        hint = f" (the file has '{close[0]}': a typo?)" if close else ""
        raise MapError(f"{where}: missing field '{name}'{hint}")
    return default


MAP_FIELDS = (
    "image",
    "resolution",
    "origin",
    "occupied_thresh",
    "free_thresh",
    "negate",
    "mode",
)
"""The fields of a ROS ``map_server`` YAML file."""


def _number(value: Any, name: str, where: Path) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise MapError(f"{where}: field '{name}' must be a number, got {value!r}")
    out = float(value)
    if not math.isfinite(out):
        raise MapError(f"{where}: field '{name}' must be finite, got {value!r}")
    return out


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
        meta = yaml.safe_load(where.read_bytes().decode("utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise MapError(f"{where}: not a valid UTF-8 YAML file: {one_line(exc)}") from exc
    except (OSError, RecursionError) as exc:
        raise MapError(f"{where}: cannot read: {one_line(exc)}") from exc
    if not isinstance(meta, dict):
        raise MapError(f"{where}: expected a YAML mapping of map_server fields")

    image_name = _field(meta, "image", where)
    if not isinstance(image_name, str) or not image_name:
        raise MapError(f"{where}: field 'image' must be a file name, got {image_name!r}")
    resolution = _number(_field(meta, "resolution", where), "resolution", where)
    if not MIN_RESOLUTION <= resolution <= MAX_RESOLUTION:
        raise MapError(
            f"{where}: field 'resolution' must be in [{MIN_RESOLUTION}, {MAX_RESOLUTION}] m, "
            f"got {resolution}"
        )
    origin = _field(meta, "origin", where)
    if not isinstance(origin, list | tuple) or len(origin) != 3:
        raise MapError(f"{where}: field 'origin' must be [x, y, yaw], got {origin!r}")
    origin_xyz = tuple(_number(v, "origin", where) for v in origin)
    if max(abs(origin_xyz[0]), abs(origin_xyz[1])) > MAX_ORIGIN:
        raise MapError(f"{where}: field 'origin' must lie within {MAX_ORIGIN} m, got {origin!r}")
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
    pixels, has_alpha = read_pixels(image_path, where)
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
