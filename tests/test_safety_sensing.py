"""Issue 11, items 1 and 2: stale and dead sensors stop the chair; unknown space is not free."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from qpshare.control.builder import build_tick
from qpshare.control.chair import ChairParams, apply_limits
from qpshare.control.coordinators import Coordinator, QPCoordinator
from qpshare.control.scan import Scan
from qpshare.control.sensing import SCAN_TIMEOUT, STICK_TIMEOUT, SensorPolicy, read_scans
from qpshare.control.tick import Mode, Tick
from qpshare.sim.scenarios import COORDINATORS, load_scenario, make_coordinator
from qpshare.sim.sensors import IRSensors, Laser

CHAIR = ChairParams()
NAMES = list(COORDINATORS)
LASER = Laser()
IR = IRSensors()
T = 12.0  # the tick's time [s]


def _coordinator(name: str) -> Coordinator:
    return make_coordinator(dict(COORDINATORS[name]), CHAIR)


def _wall_scan(clearance: float = 0.4, stamp: float = T) -> Scan:
    """The front laser of a chair at q = 0, heading +x, a wall ``clearance`` ahead of its disc."""
    sx = CHAIR.laser_offset - CHAIR.d  # the laser is this far ahead of q
    wall = CHAIR.radius + clearance
    a = LASER.angles
    with np.errstate(divide="ignore"):
        r = np.where(np.cos(a) > 1e-9, (wall - sx) / np.cos(a), np.inf)
    r = np.where(r < LASER.range_max, r, np.inf)
    return Scan(a, r, (sx, 0.0, 0.0), LASER.range_min, LASER.range_max, stamp=stamp)


def _ir_scan(ranges: float = math.inf, stamp: float = T) -> Scan:
    sx = -CHAIR.d
    r = np.full(len(IR.bearings), ranges)
    return Scan(np.asarray(IR.bearings), r, (sx, 0.0, 0.0), IR.range_min, IR.range_max, stamp=stamp)


def _with(
    scan: Scan,
    ranges: Any = None,
    origin: tuple[float, float, float] | None = None,
    stamp: float | None = None,
) -> Scan:
    r = scan.ranges if ranges is None else np.broadcast_to(ranges, scan.ranges.shape).copy()
    return Scan(
        scan.angles,
        r,
        scan.origin if origin is None else origin,
        scan.range_min,
        scan.range_max,
        stamp=scan.stamp if stamp is None else stamp,
    )


def _tick(scans: Any, stick: tuple[float, float] | None = (1.0, 0.0), **kw: Any) -> Tick:
    args: dict[str, Any] = {
        "q": (0.0, 0.0),
        "theta": 0.0,
        "chair": CHAIR,
        "stick": stick,
        "scans": scans,
        "time": T,
        "stick_stamp": T,
    }
    return build_tick(**(args | kw))


def _forward(u: np.ndarray) -> float:
    return float(u[0])


def test_the_healthy_wall_scan_is_seen() -> None:
    tick = _tick([_wall_scan(), _ir_scan()])
    assert tick.flags == ()
    assert len(tick.obstacles) > 50
    nearest = float(np.min(np.hypot(*tick.obstacles.T))) - CHAIR.radius
    assert nearest == pytest.approx(0.4)
    for name in NAMES:
        d = _coordinator(name).decide(tick)
        assert d.mode != Mode.FAULT


DEAD = {
    "all nan": (np.nan, "scan_failed"),
    "all range_max": (LASER.range_max, "scan_failed"),
    "all +inf": (np.inf, "scan_blank"),
    "all below range_min": (0.01, "scan_failed"),
    "all negative": (-1.0, "scan_failed"),
}


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("dead", list(DEAD))
def test_a_dead_laser_with_a_wall_ahead_stops_every_coordinator(name: str, dead: str) -> None:
    value, flag = DEAD[dead]
    scans = [_with(_wall_scan(), value), _ir_scan()]
    # also when a memory still hands over the wall: a fault outranks what is known
    for returns in (None, _wall_scan().obstacle_points()):
        tick = _tick(scans, returns=returns)
        assert flag in tick.flags and flag in tick.faults
        d = _coordinator(name).decide(tick)
        assert d.mode == Mode.FAULT and flag in d.flags
        assert np.all(d.u == 0.0) and np.all(d.nu == 0.0)
        assert d.solver.status == "fault"


@pytest.mark.parametrize("name", NAMES)
def test_stale_or_frozen_inputs_stop_the_chair(name: str) -> None:
    c = _coordinator(name)
    fresh = [_wall_scan(), _ir_scan()]
    cases: dict[str, dict[str, Any]] = {
        "scan_stale": {"scans": [_wall_scan(stamp=T - SCAN_TIMEOUT - 0.01), _ir_scan()]},
        "stick_stale": {"scans": fresh, "stick_stamp": T - STICK_TIMEOUT - 0.01},
        "pose_invalid": {"scans": fresh, "q": (math.nan, 0.0)},
        "odometry_invalid": {"scans": fresh, "nu_prev": (math.inf, 0.0)},
    }
    for flag, kw in cases.items():
        tick = _tick(**kw)
        assert tick.faults == (flag,), (flag, tick.flags)
        d = c.decide(tick)
        assert d.mode == Mode.FAULT and flag in d.flags and not np.any(d.u)
    # a stale IR scan is a stale sensor too, and a scan stamped in the future by more than the
    # timeout means the clocks disagree
    assert "scan_stale" in _tick([_wall_scan(), _ir_scan(stamp=T - 1.0)]).faults
    assert "scan_stale" in _tick([_wall_scan(stamp=T + 1.0), _ir_scan()]).faults
    assert "scan_stale" in _tick([_wall_scan(stamp=math.nan), _ir_scan()]).faults
    # within the timeouts nothing is flagged
    ok = _tick(
        [_wall_scan(stamp=T - SCAN_TIMEOUT + 0.01), _ir_scan()],
        stick_stamp=T - STICK_TIMEOUT + 0.01,
    )
    assert ok.faults == ()


def test_a_frozen_stick_stops_the_chair_once_its_timeout_has_passed() -> None:
    """The stick reads 'full ahead' at t = 0 and never again; the chair moves, then stops."""
    qp = _coordinator("qp")
    modes = []
    for k in range(20):
        t = 0.05 * k
        tick = _tick([_with(_wall_scan(3.0), stamp=t), _ir_scan(stamp=t)], time=t, stick_stamp=0.0)
        modes.append(qp.decide(tick).mode)
    fresh = int(STICK_TIMEOUT / 0.05)
    assert set(modes[:fresh]) <= {Mode.MANUAL, Mode.LIMITED}  # from rest: the limits shape it
    assert modes[-5:] == [Mode.FAULT] * 5


def test_a_failed_ir_sensor_or_a_lost_sensor_pose_is_a_fault() -> None:
    assert "scan_failed" in _tick([_wall_scan(), _ir_scan(math.nan)]).faults
    lost = _with(_wall_scan(), origin=(math.nan, 0.0, 0.0))
    assert "scan_failed" in _tick([lost, _ir_scan()]).faults
    # a short-range sensor that sees nothing is not blank: IR cones see nothing most of the time
    assert _tick([_wall_scan(), _ir_scan(math.inf)]).faults == ()
    # the blank check can be turned off for a chair in the open
    open_air = SensorPolicy(blank_range=math.inf)
    assert _tick([_with(_wall_scan(), math.inf)], policy=open_air).faults == ()


@pytest.mark.parametrize("name", NAMES)
def test_beams_closer_than_range_min_stop_the_chair(name: str) -> None:
    tick = _tick([_with(_wall_scan(), -math.inf), _ir_scan()])
    assert "beams_too_close" in tick.flags and "return_inside" in tick.flags
    d = _coordinator(name).decide(tick)
    assert d.mode == Mode.STOPPED and not np.any(d.u)


def _blinded(first: int, last: int) -> Scan:
    r = _wall_scan().ranges.copy()
    r[first:last] = np.nan
    return _with(_wall_scan(), r)


@pytest.mark.parametrize("name", NAMES)
def test_the_chair_does_not_move_toward_a_sector_it_cannot_see(name: str) -> None:
    c = _coordinator(name)
    mid = len(LASER.angles) // 2
    blind = _blinded(mid - 20, mid + 20)  # 20° ahead invalid, the rest sees the wall
    tick = _tick([blind, _ir_scan()])
    assert tick.faults == () and {"beams_invalid", "unknown_space"} <= set(tick.flags)
    assert len(tick.unknown)
    for stick in [(1.0, 0.0), (1.0, 0.3), (1.0, -0.3), (0.2, 0.0)]:
        d = c.decide(_tick([blind, _ir_scan()], stick=stick))
        assert np.all(tick.unknown @ d.u <= 1e-9), (stick, d)
        assert _forward(d.u) <= 1e-9
    # it may still back away from what it cannot see
    d = c.decide(_tick([blind, _ir_scan()], stick=(-0.5, 0.0)))
    assert _forward(d.u) < -0.01
    # a blind sector to the left does not stop it going right
    left = _blinded(len(LASER.angles) - 60, len(LASER.angles))
    d = c.decide(_tick([_with(_wall_scan(3.0), left.ranges), _ir_scan()], stick=(0.0, -0.5)))
    assert d.u[1] < -0.01


def test_an_ir_dropout_closes_its_side() -> None:
    r = np.full(len(IR.bearings), math.inf)
    r[0] = math.nan  # the sensor looking left (+90°)
    ir = _with(_ir_scan(), r)
    tick = _tick([_wall_scan(3.0), ir], stick=(0.0, 1.0))
    assert "unknown_space" in tick.flags and tick.faults == ()
    for name in NAMES:
        d = _coordinator(name).decide(tick)
        assert d.u[1] <= 1e-9
        d = _coordinator(name).decide(_tick([_wall_scan(3.0), ir], stick=(0.0, -1.0)))
        assert d.u[1] < -0.01


def test_single_dropouts_are_closed_by_their_neighbours() -> None:
    """A gap of a beam or two cannot hide a 5 cm object within reach: no rows, but a flag."""
    r = _wall_scan().ranges.copy()
    r[::7] = np.nan
    tick = _tick([_with(_wall_scan(), r), _ir_scan()])
    assert "beams_invalid" in tick.flags and "unknown_space" not in tick.flags
    assert len(tick.unknown) == 0


def test_more_than_half_the_beams_invalid_is_a_failed_laser() -> None:
    r = _wall_scan().ranges.copy()
    r[: len(r) // 2 + 2] = np.nan
    assert "scan_failed" in _tick([_with(_wall_scan(), r)]).faults
    r = _wall_scan().ranges.copy()
    r[: len(r) // 2 - 2] = np.nan
    tick = _tick([_with(_wall_scan(), r)])
    assert tick.faults == () and "unknown_space" in tick.flags


def test_rep117_readings() -> None:
    a = np.array([-0.2, -0.1, 0.0, 0.1, 0.2])
    r = np.array([1.0, np.inf, -np.inf, np.nan, 8.0])
    scan = Scan(a, r, (0.0, 0.0, 0.0), 0.05, 8.0)
    pts = scan.obstacle_points()
    # the return, and the too-close beam at range_min; +inf, nan and range_max show nothing
    np.testing.assert_allclose(pts, [[math.cos(0.2), -math.sin(0.2)], [0.05, 0.0]], atol=1e-12)
    np.testing.assert_allclose(scan.points(), [[math.cos(0.2), -math.sin(0.2)]], atol=1e-12)
    sensed = read_scans([scan], -5.0, 0.0, 0.35, 0.0)
    np.testing.assert_allclose(sensed.points, pts)
    assert {"beams_invalid", "beams_too_close"} <= set(sensed.flags)


def test_a_laser_dropout_of_one_in_closed_loop_never_moves_the_chair() -> None:
    sim = load_scenario("paper_room").simulator()
    sim.laser = Laser(dropout=1.0)
    sim.duration = 3.0
    ep = sim.run(0)
    assert set(ep.modes()) == {"fault"}
    assert ep.metrics["path_length"] == 0.0 and ep.metrics["collisions"] == 0
    assert sim.last_decision is not None and "scan_failed" in sim.last_decision.flags


def test_partial_dropout_in_closed_loop_is_safe() -> None:
    """Random dropout makes some ticks see less; the chair still reaches the goal unharmed."""
    sim = load_scenario("paper_room").simulator()
    sim.laser = Laser(dropout=0.2)
    ep = sim.run(3)
    assert ep.metrics["collisions"] == 0
    assert ep.metrics["reason"] in ("goal", "timeout")


def test_apply_limits_turns_a_non_finite_command_into_a_stop() -> None:
    dt = 0.05
    for bad in [(math.nan, 0.0), (0.0, math.inf), (-math.inf, math.nan)]:
        nu = apply_limits(bad, (0.6, 0.5), CHAIR, dt)
        assert np.all(np.isfinite(nu))
        np.testing.assert_allclose(nu, [0.6 - CHAIR.a_max * dt, 0.5 - CHAIR.alpha_max * dt])
    np.testing.assert_array_equal(apply_limits((math.nan, 0.0), (math.nan, 0.0), CHAIR, dt), 0.0)
    # a QP decision on a fault is a stop too
    d = QPCoordinator().decide(_tick([_with(_wall_scan(), np.nan)]))
    np.testing.assert_array_equal(apply_limits(d.nu, (0.0, 0.0), CHAIR, dt), 0.0)


def test_unknown_rows_cover_every_point_of_the_blind_sector_within_reach() -> None:
    """Brute force: every direction from q into a blind wedge is forbidden by its rows."""
    from qpshare.control.sensing import _sector_normals

    rng = np.random.default_rng(5)
    radius, far = CHAIR.radius, CHAIR.radius + 0.5
    checked = 0
    for _ in range(300):
        dist = rng.uniform(0.0, 0.34)
        bearing = rng.uniform(-math.pi, math.pi)
        sx, sy = dist * math.cos(bearing), dist * math.sin(bearing)
        lo = rng.uniform(-math.pi, math.pi)
        width = rng.uniform(0.005, 0.9 * math.pi)
        out = np.empty((3, 2))
        k = _sector_normals(out, 0, sx, sy, lo, width, radius, far)
        normals = out[:k]
        # points of the wedge between the disc and the reach circle
        a = lo + width * rng.random(4000)
        t = rng.uniform(0.0, far + dist, 4000)
        px, py = sx + t * np.cos(a), sy + t * np.sin(a)
        d = np.hypot(px, py)
        inside = (d >= radius) & (d <= far)
        dirs = np.stack([px[inside], py[inside]], axis=1) / d[inside, None]
        # every u the rows allow has u·dir <= 0 for every such direction: test on the
        # extreme allowed directions (the edges of the cone {u : n·u <= 0})
        if k == 3:
            continue  # every direction forbidden
        n1, n2 = normals
        edges = [np.array([-n1[1], n1[0]]), np.array([n1[1], -n1[0]])]
        edges += [np.array([-n2[1], n2[0]]), np.array([n2[1], -n2[0]])]
        allowed = [e for e in edges if np.all(normals @ e <= 1e-12)]
        assert allowed
        for e in allowed:
            assert np.all(dirs @ e <= 1e-9)
        checked += 1
    assert checked > 200


@pytest.mark.parametrize("range_min", [0.0, 0.05])
def test_both_readers_of_a_scan_agree_with_rep117(range_min: float) -> None:
    """Scan.obstacle_points and read_scans give the same points as a vectorised REP 117 reading.

    The readings mix valid ranges, 0 (a point at the sensor: invalid even when range_min is 0),
    ``range_max`` itself, values beyond it, NaN and both infinities.
    """
    rng = np.random.default_rng(11)
    kinds = np.array([0.0, 8.0, 9.0, np.nan, np.inf, -np.inf])
    for _ in range(50):
        n = int(rng.integers(1, 60))
        r = rng.uniform(0.01, 7.9, n)
        odd = rng.random(n) < 0.15  # few enough that the laser is never counted as failed
        r[odd] = rng.choice(kinds, int(odd.sum()))
        a = np.sort(rng.uniform(-1.5, 1.5, n))
        scan = Scan(a, r, (0.3, -0.2, 0.4), range_min, 8.0)
        at = np.where(r == -np.inf, range_min, r)
        ok = (r == -np.inf) | (np.isfinite(r) & (r >= range_min) & (r < 8.0) & (r > 0.0))
        want = np.stack(
            [0.3 + at[ok] * np.cos(a[ok] + 0.4), -0.2 + at[ok] * np.sin(a[ok] + 0.4)], 1
        )
        np.testing.assert_allclose(scan.obstacle_points(), want, atol=1e-12)
        sensed = read_scans([scan], 5.0, 0.0, 0.35, 0.0)
        invalid = int((~ok & (r != np.inf)).sum())
        if invalid <= 0.5 * n:
            np.testing.assert_allclose(sensed.points, want, atol=1e-12)
            assert ("beams_invalid" in sensed.flags) == (invalid > 0)
