"""Timing helpers: medians over repeats, one call or one call per item."""

from __future__ import annotations

import time
from collections.abc import Callable

from qpshare.control.tick import Tick

__all__ = ["time_call", "time_call_each"]


def time_call(fn: Callable[[], object], repeats: int) -> list[float]:
    """Wall-clock times of repeated calls [s].

    Args:
        fn: The call to time.
        repeats: Number of calls.

    Returns:
        One time per call.
    """
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def time_call_each(fn: Callable[[Tick], object], items: list[Tick]) -> list[float]:
    """Wall-clock time of one call per item [s]."""
    out = []
    for item in items:
        t0 = time.perf_counter()
        fn(item)
        out.append(time.perf_counter() - t0)
    return out
