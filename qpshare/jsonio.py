"""Strict JSON for qpshare's files: no ``NaN`` or ``Infinity``, which strict parsers reject.

A value that is not finite (an undefined mean, an unbounded separation) is written as ``null``;
numpy scalars and arrays become plain numbers and lists.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["dumps", "plain", "write_json"]


def plain(value: Any) -> Any:
    """``value`` as plain JSON types, every non-finite number replaced by None.

    Args:
        value: Nested mappings, sequences, numbers (numpy's included), strings, booleans, None.

    Returns:
        The same structure with only ``dict``, ``list``, ``str``, ``int``, ``float``, ``bool``
        and None.

    Raises:
        TypeError: A value of another type.
    """
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, np.generic):
        return plain(value.item())
    if isinstance(value, bool) or value is None or isinstance(value, str | int):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"cannot write a {type(value).__name__} as JSON")


def dumps(value: Any) -> str:
    """Strict JSON text of ``value`` (see :func:`plain`), indented by two spaces."""
    return json.dumps(plain(value), indent=2, allow_nan=False)


def write_json(path: str | Path, value: Any) -> Path:
    """Write ``value`` as strict JSON, creating the folder.

    Args:
        path: The file.
        value: What to write (see :func:`plain`).

    Returns:
        The path written.
    """
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(dumps(value) + "\n")
    return out
