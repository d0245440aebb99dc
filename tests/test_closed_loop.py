"""The closed loop of the safety layer, small (issue 11): ``experiments/safety_closed_loop.py``.

The same seeded episodes as the experiment (its first seeds: each built-in scenario and the
shared Willow Garage map once, careless users, circles on the way and a crossing person where the
map leaves room): ``qp`` is never at fault, and a pass-through coordinator with the same users
is, so the zero means something.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest
from conftest import map_yamls
from numpy.typing import NDArray

from qpshare.control.tracking import MotionTracker
from qpshare.planning.costmap import Costmap
from qpshare.planning.grid import OccupancyGrid
from qpshare.sim.world import Circle, World

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"
NAMES = ["paper_room", "paper_room_user", "corridor_doorway", "willow_corridor"]


@pytest.fixture(scope="module")
def loop() -> Iterator[ModuleType]:
    sys.path.insert(0, str(EXPERIMENTS))
    try:
        import safety_closed_loop

        yield safety_closed_loop
    finally:
        sys.path.remove(str(EXPERIMENTS))
        sys.modules.pop("safety_closed_loop", None)


def _names() -> list[str]:
    return NAMES if any("willow" in str(p) for p in map_yamls()) else NAMES[:3]


def test_qp_is_never_at_fault_where_pass_through_is(loop: ModuleType) -> None:
    names = _names()
    for seed in range(len(names)):
        name, user = loop.assignment(seed, names)
        qp = loop.episode(name, user, seed, "qp")
        assert qp["at_fault"] == 0, qp
        passthrough = loop.episode(name, user, seed, "passthrough")
        assert passthrough["at_fault"] == 1, passthrough


def test_a_crossing_never_walks_through_a_wall_or_a_circle(loop: ModuleType) -> None:
    names = _names()
    people = 0
    for seed in range(40):
        name, _ = loop.assignment(seed, names)
        scenario = loop._scenario(name)
        circles, person = loop.draw(scenario, seed)
        if person is None:
            continue
        people += 1
        world = World(scenario.grid, [*scenario.obstacles, *circles])
        a, b = np.array(person.start), np.array(person.waypoints[0])
        for s in np.linspace(0.0, 1.0, 50):
            p = a + s * (b - a)
            assert world.distance(p, 0.0) > 0.25, (name, seed, p)
    assert people >= 10


def test_the_first_runs_ghost_would_now_stay_out(loop: ModuleType) -> None:
    """A crossing drawn 2–4 m to each side of a 1.8 m corridor is cut at its walls."""
    occ = np.zeros((120, 200), dtype=bool)
    occ[:40, :] = occ[76:, :] = True  # a corridor from y = 2 m to y = 3.8 m
    grid = OccupancyGrid(occ, resolution=0.05)
    world = World(grid, [Circle((5.0, 3.5), 0.1)])
    up = loop._free_reach(world, np.array([5.0, 2.9]), np.array([0.0, 1.0]), 3.0)
    down = loop._free_reach(world, np.array([5.0, 2.9]), np.array([0.0, -1.0]), 3.0)
    assert 0.1 <= up <= 0.2  # the circle's edge 0.5 m up, less 0.3 m of clearance
    assert 0.5 <= down <= 0.6  # the wall at y = 2 m, 0.9 m down


class _NoStop(MotionTracker):
    """The tracker as it was before its stop: ``contact_time`` never reaches the tick."""

    def update(self, *args: Any, **kwargs: Any) -> NDArray[np.float64]:
        out = super().update(*args, **kwargs)
        self.contact_time = math.inf
        return out


@pytest.mark.parametrize("seed", [20627])
def test_a_walker_passing_the_chairs_side_into_its_blind_sector_meets_it_at_rest(
    loop: ModuleType, seed: int
) -> None:
    """The Willow scenario's walker passing the chair's left side at 0.4 m/s, into its blind sector.

    With the tracker as it was before its stop, its coasting tracks and its rule for grazing
    bodies, the chair turns into the walker as the held points expire: a collision at fault.
    With them the walker meets a chair at rest, or misses it.
    """
    if "willow_corridor" not in _names():
        pytest.skip("the Willow Garage map is not in ../shared/maps")
    name, user = loop.assignment(seed, NAMES)
    assert name == "willow_corridor"
    qp = loop.episode(name, user, seed, "qp")
    assert qp["at_fault"] == 0, qp
    sim, _ = loop.simulator(name, user, seed, "qp")
    sim.tracker = _NoStop(coast=0.0, contact_margin=0.0)
    before = sim.run(seed=seed).metrics
    assert before["collisions_at_fault"] == 1, before


@pytest.mark.parametrize("seed", [40186, 43170])
def test_creeping_beside_a_circles_unseen_side_stops_short_of_it(
    loop: ModuleType, seed: int
) -> None:
    """At the doorway the chair creeps past a circle that lies beside it, in its blind sector.

    The layer knew the circle only where the laser had seen it, 10° round the circle from its
    nearest point; without the presumption of its unseen side (``presume=0``) the chair turns
    into that side at a few cm/s: a collision at fault.  With it the chair stops short.
    """
    name, user = loop.assignment(seed, NAMES)
    assert name == "corridor_doorway"
    qp = loop.episode(name, user, seed, "qp")
    assert qp["at_fault"] == 0 and qp["struck"] == 0, qp
    sim, _ = loop.simulator(name, user, seed, "qp")
    assert sim.planner is not None
    noise = max(sim.laser.noise_std, sim.ir.noise_std)  # as Scenario.simulator builds the layer
    sim.planner.costmap = Costmap(sim.planner.costmap.grid, noise_std=noise, presume=0.0)
    before = sim.run(seed=seed).metrics
    assert before["collisions_at_fault"] == 1, before
