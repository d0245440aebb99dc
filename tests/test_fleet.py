"""Several chairs and companions: lockstep stepping, mutual sensing, behaviours in closed loop."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from conftest import map_yamls

from qpshare.control.behaviours import CorridorCentering, Formation
from qpshare.control.coordinators import QPCoordinator
from qpshare.control.memory import ReturnMemory
from qpshare.control.tracking import MotionTracker
from qpshare.planning.builtin_maps import corridor_doorway, paper_room
from qpshare.planning.navigation import NavigationFunction
from qpshare.sim.fleet import ChairSpec, Companion, Fleet
from qpshare.sim.groups import (
    COMPANION_MAPS,
    band_summary,
    companion_distance,
    doorway_formation,
    follow_companion,
    slot_error,
)
from qpshare.sim.scenarios import COORDINATORS, load_scenario, make_coordinator
from qpshare.sim.simulator import TIMING_COLUMNS, Simulator
from qpshare.sim.users import Consistent
from qpshare.sim.world import Circle, ConstantVelocity, Static, Tracked, World


def _qp() -> QPCoordinator:
    return QPCoordinator(stop_rule="none", barrier_gain=1.5, speed_limits=True)


def test_a_fleet_of_one_steps_exactly_like_the_simulator() -> None:
    grid = paper_room()
    nav = NavigationFunction(grid, (8.5, 3.2), robot_radius=0.35, start=(1.25, 4.0))
    obstacles = [Circle((4.39, 5.21), 0.3), Circle((6.0, 1.0), 0.25, ConstantVelocity(0.0, 0.3))]
    fleet = Fleet(
        World(grid, obstacles), [ChairSpec("a", (1.0, 4.0, 0.0), _qp(), nav=nav)], duration=15.0
    )
    got = fleet.run(seed=7).episodes["a"]
    seed = int(np.random.SeedSequence(7).spawn(1)[0].generate_state(1)[0])
    want = Simulator(World(grid, obstacles), _qp(), (1.0, 4.0, 0.0), nav, duration=15.0).run(seed)
    for column in want.log:
        if column not in TIMING_COLUMNS:
            np.testing.assert_array_equal(got.log[column], want.log[column], err_msg=column)


def _one_chair_fleet(tracker: MotionTracker | str | None = "auto") -> tuple[Fleet, Simulator]:
    """corridor_doorway (a person crossing) as a fleet of one, and as its scenario wires it."""
    scenario = load_scenario("corridor_doorway")
    ref, parts = scenario.simulator(), scenario.simulator()  # each with its own planner
    assert ref.planner is not None and isinstance(ref.tracker, MotionTracker)
    spec = ChairSpec(
        "a",
        scenario.start,
        parts.coordinator,
        parts.user,
        parts.nav,
        parts.chair,
        planner=parts.planner,
        tracker=tracker,  # type: ignore[arg-type]
    )
    fleet = Fleet(
        parts.world,
        [spec],
        dt=ref.dt,
        duration=ref.duration,
        laser=ref.laser,
        ir=ref.ir,
        goal_tolerance=ref.goal_tolerance,
    )
    return fleet, ref


def test_a_chair_with_the_mapping_layer_gets_the_tracker_as_a_scenario_wires_it() -> None:
    fleet, ref = _one_chair_fleet()
    assert isinstance(fleet.sims[0].tracker, MotionTracker)
    got = fleet.run(seed=3).episodes["a"]
    want = ref.run(int(np.random.SeedSequence(3).spawn(1)[0].generate_state(1)[0]))
    for column in want.log:
        if column not in TIMING_COLUMNS:
            np.testing.assert_array_equal(got.log[column], want.log[column], err_msg=column)
    untracked, _ = _one_chair_fleet(None)
    assert untracked.sims[0].tracker is None
    other = untracked.run(seed=3).episodes["a"]
    assert not np.array_equal(other.log["ux"], got.log["ux"])  # the tracker changes the run
    assert Fleet(World(paper_room()), [ChairSpec("b", (1, 4, 0), _qp())]).sims[0].tracker is None


def test_chairs_see_each_other_with_their_sensors_and_trackers() -> None:
    grid = corridor_doorway()
    chairs = [
        ChairSpec("west", (2.0, 2.9, 0.0), _qp()),
        ChairSpec("east", (4.0, 2.9, math.pi), _qp()),
    ]
    fleet = Fleet(World(grid), chairs, duration=1.0)
    fleet.reset(seed=0)
    fleet.step()
    west, east = fleet.sims
    # west's laser hits east's disc: returns on a circle of the chair's radius about east's q
    pts = west.last_scan.obstacle_points()  # type: ignore[union-attr]
    gap = np.hypot(*(pts - east.q).T) - chairs[1].chair.radius
    assert np.sum(np.abs(gap) < 0.03) > 20
    agent = west.last_tick.agent("east")  # type: ignore[union-attr]
    assert agent is not None
    np.testing.assert_allclose(agent.position, [4.0 - 0.25, 2.9])
    assert agent.heading == pytest.approx(math.pi)
    assert west.last_tick.agent("west") is None  # type: ignore[union-attr]


def test_same_seed_same_fleet_run() -> None:
    a = doorway_formation(duration=6.0).run(seed=3)
    b = doorway_formation(duration=6.0).run(seed=3)
    for name in a.episodes:
        np.testing.assert_array_equal(a.episodes[name].log["x"], b.episodes[name].log["x"])
        np.testing.assert_array_equal(a.episodes[name].log["slack"], b.episodes[name].log["slack"])


def test_fleet_rejects_repeated_names_and_shared_memories() -> None:
    world = World(paper_room())
    with pytest.raises(ValueError, match="unique"):
        Fleet(world, [ChairSpec("a", (1, 4, 0), _qp()), ChairSpec("a", (2, 4, 0), _qp())])
    with pytest.raises(ValueError, match="unique"):
        Fleet(world, [ChairSpec("a", (1, 4, 0), _qp())], [Companion("a", Circle((3, 3), 0.25))])
    memory = ReturnMemory()
    with pytest.raises(ValueError, match="memory"):
        Fleet(
            world,
            [
                ChairSpec("a", (1, 4, 0), _qp(), memory=memory),
                ChairSpec("b", (2, 4, 0), _qp(), memory=memory),
            ],
        )
    tracker = MotionTracker()
    with pytest.raises(ValueError, match="tracker"):
        Fleet(
            world,
            [
                ChairSpec("a", (1, 4, 0), _qp(), tracker=tracker),
                ChairSpec("b", (2, 4, 0), _qp(), tracker=tracker),
            ],
        )
    with pytest.raises(ValueError, match="at least one"):
        Fleet(world, [])


def test_tracked_motion_holds_the_last_record() -> None:
    track = Tracked((1.0, 2.0))
    np.testing.assert_array_equal(track.offset(5.0), [0.0, 0.0])
    track.record(0.5, (1.5, 2.0), (1.0, 0.0))
    track.record(1.0, (2.0, 2.5), (0.0, 1.0))
    np.testing.assert_array_equal(track.offset(0.7), [0.5, 0.0])
    np.testing.assert_array_equal(track.offset(3.0), [1.0, 0.5])
    np.testing.assert_array_equal(track.velocity(3.0), [0.0, 1.0])
    with pytest.raises(ValueError, match="before"):
        track.record(0.2, (0.0, 0.0), (0.0, 0.0))


def _band_distances(map_name: str, seed: int) -> tuple[np.ndarray, dict[str, object]]:
    static = [c for c in COMPANION_MAPS[map_name].obstacles if isinstance(c.motion, Static)]
    run = follow_companion(map_name, obstacles=static).run(seed)
    return companion_distance(run), run.episodes["chair"].metrics


@pytest.mark.parametrize("map_name", ["paper_room", "willow"])
@pytest.mark.parametrize("seed", [0, 1])
def test_the_band_holds_in_closed_loop_where_it_is_feasible(map_name: str, seed: int) -> None:
    if map_name == "willow" and not map_yamls():
        pytest.skip("the shared maps are not beside the checkout")
    d, metrics = _band_distances(map_name, seed)
    inside = np.flatnonzero((d >= 0.9) & (d <= 2.0))
    assert len(inside)
    after = d[inside[0] :]
    # The band's rows take the companion at her current velocity; when she speeds up while
    # obstacle rows hold the chair back, the distance can leave the band briefly before the rows
    # bring it back (Willow, seed 0: 2.069 m at most, 98.3 % of ticks within 5 cm).
    assert after.min() >= 0.9 - 0.1 and after.max() <= 2.0 + 0.1
    assert band_summary(d, 0.9, 2.0)["inside"] >= 0.98
    assert metrics["reached"] and metrics["collisions"] == 0


def test_a_follower_behind_the_carer_plans_through_her_not_around_through_unseen_space() -> None:
    """Willow without the band, seed 0: 3-5 s in, the carer walking ahead and the cells she has
    just left close the corridor to the planner; planned through unseen space instead, the chair
    took a 6 m detour and timed out at 90 s. She is seen moving, so the way runs through her."""
    if not map_yamls():
        pytest.skip("the shared maps are not beside the checkout")
    metrics = follow_companion("willow", band=False).run(0).episodes["chair"].metrics
    assert metrics["reason"] == "goal", metrics
    assert metrics["collisions"] == 0
    assert metrics["time"] < 60.0


def test_without_the_band_the_chair_leaves_it() -> None:
    """The same run with the band switched off: the user, slower than the carer, falls behind."""
    static = [c for c in COMPANION_MAPS["paper_room"].obstacles if isinstance(c.motion, Static)]
    run = follow_companion("paper_room", obstacles=static, band=False).run(0)
    d = companion_distance(run)
    assert d.max() > 2.2 and band_summary(d, 0.9, 2.0)["inside"] < 0.9


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_formation_gives_way_at_the_doorway_without_collision(seed: int) -> None:
    fleet = doorway_formation()
    run = fleet.run(seed)
    leader, follower = run.episodes["leader"], run.episodes["follower"]
    for ep in (leader, follower):
        assert ep.metrics["reached"] and ep.metrics["collisions"] == 0
        assert ep.metrics["min_clearance"] > 0.0
    assert run.metrics["chair_collisions"] == 0 and run.metrics["min_separation"] > 0.1
    # the slot cannot be held through a 0.9 m door: the formation gave way, and said so
    assert follower.metrics["slack_ticks"] > 20
    # wherever it did not give way, the follower was in its slot (after first reaching it)
    error = slot_error(run, Formation("leader", (-1.1, -0.45), 0.3))
    gave_way = np.flatnonzero(follower.log["slack"] > 0.0)
    first = int(np.flatnonzero(error <= 0.3)[0])
    # in its slot from first reaching it until the door; back in it by the end
    assert first < gave_way[0]
    assert np.all(error[first : gave_way[0]] <= 0.3 + 0.05)
    assert error[-1] <= 0.3 + 0.05
    # once the door no longer forces it, the error only shrinks (the barrier's return)
    released = error[gave_way[-1] + 1 :]
    assert np.all(np.diff(released) <= 0.01)


@pytest.mark.parametrize("angle", [40.0, 60.0])
def test_corridor_centering_holds_against_a_user_who_drifts(angle: float) -> None:
    """The user pushes 40° or 60° off the plan; the corridor of ``corridor_doorway`` runs along
    x from 0 to 8 m between walls at y = 2.0 and 3.8 m, so its middle is y = 2.9 m."""
    scenario = load_scenario("corridor_doorway")
    spreads = {}
    for on in (True, False):
        behaviours = (CorridorCentering(0.15),) if on else ()
        base = make_coordinator(COORDINATORS["qp"], scenario.chair)
        assert isinstance(base, QPCoordinator)
        qp = replace(base, behaviours=behaviours)
        sim = Simulator(
            World(scenario.grid),
            qp,
            scenario.start,
            scenario.navigation(),
            Consistent(angle=math.radians(angle), gain=0.7),
            scenario.chair,
            duration=40.0,
        )
        episode = sim.run(seed=0)
        assert episode.metrics["reached"] and episode.metrics["collisions"] == 0
        inside = (episode.log["qx"] > 2.0) & (episode.log["qx"] < 7.0)
        spreads[on] = float(np.abs(episode.log["qy"][inside] - 2.9).max())
    assert spreads[True] <= 0.15 + 0.01
    assert spreads[False] > 0.19
