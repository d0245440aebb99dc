"""The memory of returns: what it keeps, what it forgets, and the doorway it must not forget."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qpshare.control.memory import ReturnMemory
from qpshare.control.scan import Scan
from qpshare.sim.scenarios import COORDINATORS, load_scenario, make_coordinator
from qpshare.sim.simulator import Simulator
from qpshare.sim.users import Consistent
from qpshare.sim.world import World


def _fan(origin: tuple[float, float, float], ranges: float) -> Scan:
    angles = np.radians(np.arange(-90.0, 90.5, 0.5))
    return Scan(angles, np.full(len(angles), ranges), origin, 0.05, 8.0)


def test_a_still_chair_remembers_until_the_backstop() -> None:
    memory = ReturnMemory(travel=1.5, horizon=60.0)
    q = np.zeros(2)
    memory.update(np.array([[0.0, 1.7]]), q, 0.0)  # beyond reach, then out of view
    for t in np.arange(1.0, 60.0, 1.0):
        assert len(memory.update(np.zeros((0, 2)), q, float(t))) == 1
    assert len(memory.update(np.zeros((0, 2)), q, 60.5)) == 0


def test_a_return_beside_the_body_outlives_the_backstop() -> None:
    memory = ReturnMemory(travel=1.5, horizon=60.0)
    q = np.zeros(2)
    memory.update(np.array([[0.0, 0.6]]), q, 0.0)  # beside the chair, never seen again
    assert len(memory.update(np.zeros((0, 2)), q, 600.0)) == 1


def test_travel_forgets_a_return_the_chair_no_longer_sees() -> None:
    memory = ReturnMemory(travel=1.5, horizon=1e9, radius=10.0)
    memory.update(np.array([[0.0, 0.0]]), np.array([1.6, 0.0]), 0.0)
    travelled = 0.0
    angle = 0.0
    q_prev = np.array([1.6, 0.0])
    kept = True
    while kept:
        angle += 0.03  # circle round the return, 1.6 m away: beyond reach, within the radius
        q = 1.6 * np.array([math.cos(angle), math.sin(angle)])
        travelled += float(np.hypot(*(q - q_prev)))
        q_prev = q
        kept = len(memory.update(np.zeros((0, 2)), q, angle)) == 1
    assert 1.5 < travelled < 1.5 + 0.06


def test_travel_beside_a_return_does_not_forget_it() -> None:
    """Regression (issue 11): a chair wandering round a pillar it saw once forgot it after
    1.5 m of travel although the pillar stayed beside it, and drove into it."""
    memory = ReturnMemory()
    memory.update(np.array([[0.0, 0.0]]), np.array([0.5, 0.0]), 0.0)
    q = np.array([0.5, 0.0])
    travelled = 0.0
    for k in range(1, 400):  # about 20 m round the return, 0.5 m from it
        angle = 0.05 * k
        q_new = 0.5 * np.array([math.cos(angle), math.sin(angle)])
        travelled += float(np.hypot(*(q_new - q)))
        q = q_new
        assert len(memory.update(np.zeros((0, 2)), q, 0.05 * k)) == 1
    assert travelled > 9.0
    # a beam that passes through where it was clears it
    toward = math.atan2(-q[1], -q[0])
    assert len(memory.update(np.zeros((0, 2)), q, 30.0, _fan((*q, toward), 3.0))) == 0


def test_returns_not_kept_are_given_back_once_and_do_not_displace_remembered_ones() -> None:
    memory = ReturnMemory()
    q = np.zeros(2)
    memory.update(np.array([[0.0, 0.8]]), q, 0.0)
    # a kept return, and an unkept one on the same lattice cell as the remembered one
    new = np.array([[0.5, 0.5], [0.001, 0.801]])
    out = memory.update(new, q, 0.1, keep=[True, False])
    assert sorted(map(tuple, out)) == sorted([(0.0, 0.8), (0.5, 0.5), (0.001, 0.801)])
    # next tick the unkept one is gone, and the remembered one it sat on is still there
    assert sorted(map(tuple, memory.update(np.zeros((0, 2)), q, 0.2))) == [(0.0, 0.8), (0.5, 0.5)]
    assert sorted(map(tuple, memory.points)) == [(0.0, 0.8), (0.5, 0.5)]
    with pytest.raises(ValueError, match="keep"):
        memory.update(new, q, 0.3, keep=[True])


def test_memory_settings_are_checked() -> None:
    with pytest.raises(ValueError, match="reach"):
        ReturnMemory(reach=2.5, radius=2.0)
    with pytest.raises(ValueError, match="travel"):
        ReturnMemory(travel=math.nan)


def test_a_beam_through_a_remembered_return_clears_it() -> None:
    memory = ReturnMemory()
    memory.update(np.array([[1.0, 0.0]]), np.zeros(2), 0.0)  # a person who then walks away
    seen_beyond = _fan((0.0, 0.0, 0.0), 3.0)
    assert len(memory.update(np.zeros((0, 2)), np.zeros(2), 0.05, seen_beyond)) == 0
    memory.update(np.array([[1.0, 0.0]]), np.zeros(2), 0.1)
    seen_at = _fan((0.0, 0.0, 0.0), 1.02)  # the beam stops at it: still there
    assert len(memory.update(np.zeros((0, 2)), np.zeros(2), 0.15, seen_at)) == 1


def test_returns_far_from_the_chair_are_dropped() -> None:
    memory = ReturnMemory(radius=1.2, reach=0.85)
    memory.update(np.array([[0.0, 1.0]]), np.zeros(2), 0.0)
    assert len(memory.update(np.zeros((0, 2)), np.array([0.0, -0.3]), 0.1)) == 0


def _doorway_run(angle: float, c_min: float, memory: ReturnMemory) -> dict[str, object]:
    scenario = load_scenario("corridor_doorway")
    sim = Simulator(
        World(scenario.grid),
        make_coordinator({**COORDINATORS["qp"], "c_min": c_min}, scenario.chair),
        scenario.start,
        scenario.navigation(),
        Consistent(angle=math.radians(angle), gain=0.7),
        scenario.chair,
        duration=40.0,
        memory=memory,
    )
    return sim.run(seed=0).metrics


def test_a_chair_waiting_beside_a_door_frame_does_not_forget_it() -> None:
    """Regression: a user pushing 40° off the plan; with a 10 cm barrier the 0.9 m door looks
    too narrow and the chair waits beside its frame, which neither the laser (ahead of q) nor
    the side IR cones (at the axle) see.  A memory that aged in time forgot the frame after
    10 s and the chair drove into it; one that ages in distance travelled keeps it."""
    for angle in (40.0, 60.0):
        metrics = _doorway_run(angle, 0.1, ReturnMemory())
        assert metrics["collisions"] == 0 and float(metrics["min_clearance"]) > 0.05  # type: ignore[arg-type]
    aged_in_time = _doorway_run(40.0, 0.1, ReturnMemory(travel=math.inf, horizon=10.0, reach=0.0))
    assert aged_in_time["collisions"] == 1  # the failure the default memory prevents


def test_with_the_default_barrier_the_chair_passes_the_door() -> None:
    for angle in (0.0, 25.0, 40.0, 60.0):
        metrics = _doorway_run(angle, 0.05, ReturnMemory())
        assert metrics["reached"] and metrics["collisions"] == 0
        assert float(metrics["min_clearance"]) > 0.03  # type: ignore[arg-type]
