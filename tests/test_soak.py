"""A small static soak: the layer's memory does not grow with the ticks (issue 11).

The long run (10⁶ ticks) is ``experiments/safety_soak.py``; this is the same episode, shorter.
A leak of one logged row a tick (about 0.85 kB) would add about 8 MB over the measured part.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"
TICKS = 8_000
EVERY = 500
WARM_UP = 2_000
"""Ticks before the first sample that counts: compiled kernels, caches and the layer fill up."""
GROWTH_MB = 4.0
HELD_GROWTH_MB = 1.0
"""Growth allowed of what is held after ``malloc_trim`` (about 0.3 MB here, the caches filling)."""
BLOCKS_GROWTH = 3_000
"""Growth allowed of Python's allocated blocks; a leak of one object a tick would add 6,000."""


def test_a_long_static_episode_keeps_its_memory_bounded(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.syspath_prepend(str(EXPERIMENTS))
    import safety_soak

    res = safety_soak.soak(TICKS, EVERY)
    sys.modules.pop("safety_soak", None)
    ticks, rss = np.array(res["rss_mb"]).T
    after = rss[ticks >= WARM_UP]
    assert len(after) >= 10
    assert after.max() - after[0] < GROWTH_MB, res["rss_mb"]
    slope = np.polyfit(ticks[ticks >= WARM_UP], after, 1)[0] * (TICKS - WARM_UP)
    assert slope < GROWTH_MB / 2, res["rss_mb"]
    assert np.isfinite(res["tick_ms_p99"]) and res["tick_ms_p50"] > 0.0
    ticks, held = np.array(res["held_mb"]).T
    if np.isfinite(held).all():  # glibc: what the allocator still holds after giving pages back
        after = held[ticks >= WARM_UP]
        assert after.max() - after[0] < HELD_GROWTH_MB, res["held_mb"]
    ticks, blocks = np.array(res["python_blocks"]).T
    after = blocks[ticks >= WARM_UP]
    assert after.max() - after[0] < BLOCKS_GROWTH, res["python_blocks"]
