"""Regressions of issue 11 item 5: seeded wandering runs that collided before and do not now."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qpshare.control.chair import ChairParams
from qpshare.control.constraints import ObstacleConstraint
from qpshare.control.memory import ReturnMemory
from qpshare.planning.builtin_maps import builtin_map
from qpshare.sim.scenarios import COORDINATORS, make_coordinator
from qpshare.sim.simulator import Simulator
from qpshare.sim.users import Wandering
from qpshare.sim.world import Circle, World


def _run(seed: int, memory: ReturnMemory, duration: float) -> dict[str, object]:
    """Six unmodelled circles in the paper's room, `qp` without the map, a wandering user."""
    rng = np.random.default_rng(seed)
    circles: list[Circle] = []
    while len(circles) < 6:
        c = (float(rng.uniform(1, 8)), float(rng.uniform(1, 6)))
        if math.hypot(c[0] - 1.25, c[1] - 4) > 1.0:
            circles.append(Circle(c, float(rng.uniform(0.1, 0.4))))
    chair = ChairParams()
    sim = Simulator(
        World(builtin_map("paper_room"), circles),
        make_coordinator(COORDINATORS["qp-nomap"], chair),
        (1.0, 4.0, 0.0),
        None,
        Wandering(),
        chair,
        duration=duration,
        memory=memory,
    )
    return sim.run(seed=seed).metrics


def test_turning_at_the_omega_limit_beside_a_circle(monkeypatch: pytest.MonkeyPatch) -> None:
    """Seed 118: rows on q's velocity alone let the rim swing into a circle beside the chair."""
    before = ReturnMemory(radius=1.2, reach=0.0)  # the memory of before, to isolate the rows
    assert _run(118, before, 20.0)["collisions"] == 0
    monkeypatch.setattr(ObstacleConstraint, "turn", lambda self, dt=None: 0.0)
    assert _run(118, before, 20.0)["collisions"] == 1  # the single row of before


def test_a_circle_seen_a_while_ago_is_not_forgotten() -> None:
    """Seed 54: a memory that drops what lies beyond 1.2 m of q (as the one of before did)
    forgot a circle and the chair, curling back beside it, drove into it."""
    assert _run(54, ReturnMemory(), 44.0)["collisions"] == 0
    assert _run(54, ReturnMemory(radius=1.2, reach=0.85), 44.0)["collisions"] == 1
