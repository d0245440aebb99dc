"""A laser that sees nothing is dead, unless the map itself puts nothing within its range."""

from __future__ import annotations

import numpy as np

from qpshare.control.chair import ChairParams
from qpshare.planning.grid import OccupancyGrid
from qpshare.planning.navigation import NavigationFunction
from qpshare.sim.scenarios import COORDINATORS, make_coordinator
from qpshare.sim.sensors import Laser
from qpshare.sim.simulator import Simulator
from qpshare.sim.world import World


def _hall(laser: Laser) -> Simulator:
    """A 40 m hall, walls only at its edges: from its middle an 8 m laser sees nothing."""
    occ = np.zeros((400, 400), dtype=bool)
    occ[[0, -1], :] = occ[:, [0, -1]] = True
    grid = OccupancyGrid(occ, resolution=0.1)
    chair = ChairParams()
    nav = NavigationFunction(grid, (24.0, 20.0), robot_radius=chair.radius)
    coordinator = make_coordinator(COORDINATORS["qp-nomap"], chair)
    return Simulator(World(grid), coordinator, (20.0, 20.0, 0.0), nav, laser=laser, duration=20.0)


def test_the_open_hall_is_not_a_dead_laser() -> None:
    ep = _hall(Laser()).run(0)
    assert ep.metrics["reason"] == "goal"
    assert "fault" not in ep.modes()


def test_a_dead_laser_in_the_hall_is_still_a_fault() -> None:
    ep = _hall(Laser(dropout=1.0)).run(0)
    assert ep.metrics["path_length"] < 0.01
    assert set(ep.modes()) == {"fault"}
