"""Social-force people against the closed form of Helbing and Molnár, and whose collisions."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from qpshare.control.chair import ChairParams
from qpshare.control.coordinators_passthrough import PassThroughCoordinator
from qpshare.planning.grid import OccupancyGrid
from qpshare.sim.contact import at_fault, contact_normal
from qpshare.sim.people import Body, Crowd, Person, SocialForce, pair_force
from qpshare.sim.scenarios import COORDINATORS, make_coordinator
from qpshare.sim.simulator import Simulator
from qpshare.sim.users import Autonomous, Careless
from qpshare.sim.world import Circle, World

PRM = SocialForce()


def _potential(r: np.ndarray, v: np.ndarray, contact: float) -> float:
    """V₀ exp((ρ − b)/σ) with b the semi-minor axis of Helbing and Molnár's ellipse."""
    step = float(np.hypot(*v)) * PRM.step_time
    e = v / np.hypot(*v) if step > 0 else np.zeros(2)
    a, c = float(np.hypot(*r)), float(np.hypot(*(r - step * e)))
    b = 0.5 * math.sqrt((a + c) ** 2 - step**2)
    return PRM.v0_potential * math.exp((contact - b) / PRM.sigma)


def test_a_still_body_repels_along_the_line_with_the_exponential_law() -> None:
    for dist in (0.4, 0.7, 1.5):
        r = dist * np.array([0.6, 0.8])
        f = pair_force(r, (0.0, 0.0), 0.5, PRM)
        expected = PRM.v0_potential / PRM.sigma * math.exp((0.5 - dist) / PRM.sigma)
        assert f == pytest.approx(expected * np.array([0.6, 0.8]), rel=1e-12)


def test_the_force_of_a_moving_body_is_minus_the_gradient_of_its_potential() -> None:
    rng = np.random.default_rng(3)
    for _ in range(200):
        r = rng.uniform(-2.0, 2.0, 2)
        v = rng.uniform(-1.5, 1.5, 2)
        if np.hypot(*r) < 0.2:
            continue
        h = 1e-6
        grad = np.array(
            [
                (_potential(r + h * e, v, 0.5) - _potential(r - h * e, v, 0.5)) / (2 * h)
                for e in np.eye(2)
            ]
        )
        assert pair_force(r, v, 0.5, PRM) == pytest.approx(-grad, rel=1e-5, abs=1e-9)
    # the ellipse stretches along β's motion: ahead of it the push is stronger than behind
    ahead = np.hypot(*pair_force((1.0, 0.3), (1.0, 0.0), 0.5, PRM))
    behind = np.hypot(*pair_force((-1.0, 0.3), (1.0, 0.0), 0.5, PRM))
    assert ahead > behind


def test_alone_a_person_relaxes_to_the_desired_velocity() -> None:
    crowd = Crowd([Person((0.0, 0.0), ((100.0, 0.0),), speed=1.2)])
    for k in range(50):
        crowd.step(0.05 * k, 0.05)
    # explicit Euler of dv/dt = (v0 − v)/τ over 250 steps of 0.01 s, against e^(−t/τ)
    h = PRM.substep
    exact = 1.2 * (1.0 - math.exp(-2.5 / PRM.tau))
    discrete = 1.2 * (1.0 - (1.0 - h / PRM.tau) ** 250)
    assert crowd.velocity[0] == pytest.approx([discrete, 0.0], abs=1e-9)
    assert discrete == pytest.approx(exact, abs=0.01)


def _wall_grid() -> OccupancyGrid:
    occ = np.zeros((40, 40), dtype=bool)
    occ[:, :10] = True  # wall face at x = 0.5 m (cells of 5 cm)
    return OccupancyGrid(occ, resolution=0.05)


def test_a_wall_pushes_with_the_exponential_law() -> None:
    grid = _wall_grid()
    # walking along the wall: the wall's push is across, the desired velocity along it
    crowd = Crowd([Person((1.0, 1.01), ((1.0, 1.9),), speed=1.0, radius=0.25)], grid=grid)
    acc = crowd.acceleration(0.0, ())
    gap = 1.0 - 0.5  # from the centre, as Helbing and Molnár measure it
    assert acc[0] == pytest.approx(
        [PRM.u0 / PRM.wall_range * math.exp(-gap / PRM.wall_range), 1.0 / PRM.tau], rel=1e-9
    )


@pytest.mark.parametrize(
    "person",
    [
        Person((0.8, 1.0), ((0.8, 1.2),), speed=1.0, start_time=100.0),  # not started yet
        Person((0.8, 1.0), (), speed=1.0),  # nowhere to go
    ],
    ids=["waiting", "without-waypoints"],
)
def test_a_standing_person_is_not_pushed_off_the_wall(person: Person) -> None:
    # 0.3 m from the wall the law gives 11 m/s²: a walker feels it, a person standing does not
    crowd = Crowd([person], grid=_wall_grid())
    for k in range(100):
        crowd.step(0.05 * k, 0.05)
    assert crowd.position[0] == pytest.approx([0.8, 1.0], abs=1e-12)
    assert crowd.velocity[0] == pytest.approx([0.0, 0.0], abs=1e-12)


def test_a_person_who_arrives_beside_a_wall_stays_there() -> None:
    # walks 1 m along the wall, 0.3 m from it, to a stop; the walls of the model used to push a
    # standing person back off the wall at up to 1.3 v0, into the middle of the corridor
    crowd = Crowd([Person((0.8, 0.3), ((0.8, 1.3),), speed=1.0)], grid=_wall_grid())
    for k in range(200):
        crowd.step(0.05 * k, 0.05)
    assert crowd._next[0] == 1  # arrived
    x_arrived = float(crowd.position[0, 0])
    for k in range(200, 400):
        crowd.step(0.05 * k, 0.05)
    assert float(np.hypot(*crowd.velocity[0])) < 1e-3
    assert float(crowd.position[0, 0]) == pytest.approx(x_arrived, abs=0.05)


def test_a_wall_stops_a_standing_person_pushed_toward_it() -> None:
    crowd = Crowd([Person((0.8, 1.0), (), speed=1.0)], grid=_wall_grid())
    crowd.velocity[0] = (-0.5, 0.0)  # shoved toward the wall, 5 cm from it
    for k in range(40):
        crowd.step(0.05 * k, 0.05)
    assert float(crowd.position[0, 0]) - 0.5 > 0.25  # the body (0.25 m) stops short of the face
    assert float(np.hypot(*crowd.velocity[0])) < 0.05


def _head_on(attentive: bool) -> float:
    crowd = Crowd(
        [
            Person((0.0, 0.0), ((8.0, 0.05),), attentive=attentive),
            Person((8.0, 0.0), ((0.0, -0.05),), attentive=attentive),
        ]
    )
    closest = math.inf
    for k in range(200):
        crowd.step(0.05 * k, 0.05)
        closest = min(closest, float(np.hypot(*(crowd.position[0] - crowd.position[1]))))
    return closest - 0.5


def test_two_people_head_on_pass_each_other_unless_inattentive() -> None:
    assert _head_on(True) > 0.05
    assert _head_on(False) < 0.0


def test_the_inattentive_share_is_drawn_per_episode() -> None:
    people = [Person((float(i), 0.0), ()) for i in range(200)]
    crowd = Crowd(people, inattentive=0.3)
    crowd.reset(np.random.default_rng(0))
    assert 0.2 < 1.0 - crowd.attentive.mean() < 0.4
    with pytest.raises(ValueError, match="inattentive"):
        Crowd(people, inattentive=1.5)


def _room() -> OccupancyGrid:
    occ = np.zeros((80, 120), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    return OccupancyGrid(occ, resolution=0.05)


def _walker(attentive: bool) -> dict[str, object]:
    """A person walks straight at a chair standing still in a room."""
    grid = _room()
    crowd = Crowd([Person((5.5, 2.0), ((1.0, 2.0),), speed=1.0, attentive=attentive)], grid)
    chair = ChairParams()
    sim = Simulator(
        World(grid, crowd.obstacles),
        make_coordinator(COORDINATORS["qp"], chair),
        (2.0, 2.0, 0.0),
        None,
        Autonomous(),
        chair,
        duration=8.0,
        people=crowd,
    )
    return sim.run(seed=0).metrics


def test_a_person_who_walks_into_a_still_chair_struck_it() -> None:
    hit = _walker(False)
    assert hit["collisions"] == 1
    assert hit["collisions_struck"] == 1 and hit["collisions_at_fault"] == 0
    avoided = _walker(True)
    assert avoided["collisions"] == 0 and float(avoided["min_clearance"]) > 0.0  # type: ignore[arg-type]


def test_a_chair_that_drives_into_a_static_circle_is_at_fault() -> None:
    grid = _room()
    chair = ChairParams()
    sim = Simulator(
        World(grid, [Circle((4.0, 2.0), 0.3)]),
        PassThroughCoordinator(chair),  # nothing between the careless push and the motors
        (2.0, 2.0, 0.0),
        None,
        Careless(),
        chair,
        duration=8.0,
        memory=None,
    )
    m = sim.run(seed=0).metrics
    assert m["collisions"] == 1
    assert m["collisions_at_fault"] == 1 and m["collisions_struck"] == 0


def test_contact_normal_points_at_what_was_hit() -> None:
    world = World(_room(), [Circle((3.0, 2.0), 0.3)])
    n = contact_normal(world, (2.4, 2.0), 0.0)
    assert n == pytest.approx([1.0, 0.0])
    wall = contact_normal(world, (0.3, 3.0), 0.0)  # the wall column x in [0, 0.05]
    assert wall == pytest.approx([-1.0, 0.0])
    assert at_fault((0.3, 0.0), n) and not at_fault((0.0, 0.0), n) and not at_fault((-0.2, 0.1), n)
    assert Body((0.0, 0.0), (0.0, 0.0), 0.3).radius == 0.3


def test_a_person_who_starts_beside_a_wall_accelerates_as_a_person_can() -> None:
    # 5 cm from the wall the walls' law gives 17 m/s² on top of the walk's own 2 m/s²
    grid = _wall_grid()
    person = Person((0.8, 1.0), ((1.9, 1.0),), speed=1.0)
    free = Crowd([person], grid=grid, params=replace(PRM, max_accel=math.inf))
    capped = Crowd([person], grid=grid)
    for crowd in (free, capped):
        crowd.step(0.0, 0.1)
    assert float(np.hypot(*free.velocity[0])) > 1.0  # at the speed cap after 0.1 s
    assert float(np.hypot(*capped.velocity[0])) == pytest.approx(0.1 * PRM.max_accel, rel=1e-9)
