"""Reading a map image safely: its declared size is checked before it is decoded."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from PIL import Image, UnidentifiedImageError

from qpshare.errors import MapError, one_line

__all__ = ["MAX_CELLS", "MAX_ORIGIN", "MAX_RESOLUTION", "MIN_RESOLUTION", "read_pixels"]

MAX_CELLS = 64_000_000
"""Largest map :func:`load_map` reads: 64 million cells (8000 x 8000, a 400 m square at 5 cm).
The declared size is checked before the image is decoded, so a decompression bomb or a header
that declares 100000 x 100000 gives a :class:`~qpshare.errors.MapError`, not a memory blow-up."""

MIN_RESOLUTION = 1e-4
"""Finest cell :func:`load_map` accepts [m] (0.1 mm)."""

MAX_RESOLUTION = 1e3
"""Coarsest cell :func:`load_map` accepts [m] (1 km)."""

MAX_ORIGIN = 1e7
"""Largest |x| or |y| of a map's origin :func:`load_map` accepts [m] (beyond it, world points
lose their centimetres in double precision)."""


def read_pixels(image_path: Path, where: Path) -> tuple[NDArray[np.uint8], bool]:
    """The pixels (rows, cols, channels) of a map image and whether it has alpha.

    Raises:
        MapError: The file is missing, unreadable, or declares more than MAX_CELLS cells.
    """
    try:
        found = image_path.is_file()
    except OSError as exc:  # a name too long for the file system, say
        raise MapError(f"{where}: field 'image': {one_line(exc)}") from exc
    if not found:
        raise MapError(f"{where}: field 'image': file not found: {image_path}")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            opened_ = Image.open(image_path)
    except (Image.DecompressionBombError, Image.DecompressionBombWarning) as exc:
        raise MapError(
            f"{where}: field 'image': {image_path} declares more than {MAX_CELLS} cells: {exc}"
        ) from exc
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as exc:
        raise MapError(
            f"{where}: field 'image': cannot read {image_path}: {one_line(exc)}"
        ) from exc
    width, height = opened_.size
    if width <= 0 or height <= 0 or width * height > MAX_CELLS:
        opened_.close()
        raise MapError(
            f"{where}: field 'image': {image_path} declares {width} x {height} cells; at most "
            f"{MAX_CELLS} are read (qpshare.planning.mapfile.MAX_CELLS)"
        )
    try:
        with opened_ as opened:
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
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError, EOFError) as exc:
        raise MapError(
            f"{where}: field 'image': cannot read {image_path}: {one_line(exc)}"
        ) from exc
    if arr.ndim == 2:
        arr = arr[:, :, None]
    return arr, has_alpha
