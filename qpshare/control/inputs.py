"""Checks of what the control layer is handed: numbers, 2-vectors and point arrays.

Each raises :class:`~qpshare.errors.InputError` naming the argument when a value has the wrong
type or shape; the values themselves (NaN, infinity) are left for the caller to judge.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qpshare.errors import InputError

__all__ = ["points", "real", "vec2"]


def vec2(value: ArrayLike | None, name: str) -> NDArray[np.float64] | None:
    """A 2-vector as floats (None stays None), or InputError naming the argument."""
    if value is None:
        return None
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (2,):
        return value
    try:
        out = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: expected a 2-vector of numbers ({exc})") from None
    if out.shape != (2,):
        raise InputError(f"{name}: expected a 2-vector, got shape {np.shape(value)}")
    return out


def real(value: object, name: str) -> float:
    """A number as a float (booleans refused), or InputError naming the argument."""
    if type(value) is float:
        return value
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise InputError(f"{name}: expected a number, got {value!r}")
    return float(value)


def points(value: ArrayLike, name: str) -> NDArray[np.float64]:
    """An array (k, 2) of points, or InputError naming the argument."""
    if (
        type(value) is np.ndarray
        and value.dtype == np.float64
        and value.ndim == 2
        and value.shape[1] == 2
    ):
        return value
    try:
        out = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: expected an array of points (k, 2) ({exc})") from None
    if out.size == 0:
        return np.zeros((0, 2))
    if out.ndim != 2 or out.shape[1] != 2:
        raise InputError(f"{name}: expected an array of points (k, 2), got shape {out.shape}")
    return out
