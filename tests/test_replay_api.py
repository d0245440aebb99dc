"""The control-layer pieces a replay needs: REP 117 from raw readings, the user's (v, ω) in a
tick, the mode of a command changed only by the chair's limits, a sensor's pose to q."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qpshare.control.builder import build_tick
from qpshare.control.chair import ChairParams, J, axle_from_sensor
from qpshare.control.coordinators import PaperCoordinator, QPCoordinator
from qpshare.control.scan import Scan
from qpshare.control.tick import Mode

RAW = [math.nan, math.inf, -math.inf, 81.91, 60.0, 50.0, 49.99, 0.0, -1.0, 0.005, 0.01, 1.5]


def test_from_readings_maps_raw_readings_to_rep117() -> None:
    scan = Scan.from_readings(
        RAW,
        origin=(1.0, 2.0, 0.5),
        range_min=0.01,
        range_max=50.0,
        angle_min=-0.5,
        angle_increment=0.1,
        max_range_marker=81.91,
    )
    # by hand: nan stays, ±inf stay, the marker and beyond range_max are +inf, range_max itself
    # is a reading, 0 / negative / below range_min are invalid (nan), the rest stay
    nan, inf = math.nan, math.inf
    expected = [nan, inf, -inf, inf, inf, 50.0, 49.99, nan, nan, nan, 0.01, 1.5]
    np.testing.assert_array_equal(scan.ranges, expected)
    np.testing.assert_allclose(scan.angles, -0.5 + 0.1 * np.arange(len(RAW)))
    assert scan.origin == (1.0, 2.0, 0.5)
    assert (scan.range_min, scan.range_max) == (0.01, 50.0)


def test_from_readings_too_close_and_marker_at_range_max() -> None:
    scan = Scan.from_readings(
        RAW,
        origin=(0.0, 0.0, 0.0),
        range_min=0.01,
        range_max=50.0,
        angles=np.linspace(-1, 1, len(RAW)),
        max_range_marker=50.0,  # a CARMEN laser writes its maximum range for "no return"
        too_close="-inf",
    )
    inf = math.inf
    expected = [math.nan, inf, -inf, inf, inf, inf, 49.99, -inf, -inf, -inf, 0.01, 1.5]
    np.testing.assert_array_equal(scan.ranges, expected)
    # -inf is "too close to measure": an obstacle at range_min, the conservative reading
    pts = scan.obstacle_points()
    assert len(pts) == 3 + 4  # 49.99, 0.01, 1.5 and the four -inf
    assert np.sum(np.isclose(np.hypot(*pts.T), 0.01)) == 5


def test_from_readings_rejects_bad_angles() -> None:
    with pytest.raises(ValueError, match="angles"):
        Scan.from_readings([1.0, 2.0], origin=(0, 0, 0), range_min=0.0, range_max=5.0)
    with pytest.raises(ValueError, match="2 readings but 3"):
        Scan.from_readings(
            [1.0, 2.0], origin=(0, 0, 0), range_min=0.0, range_max=5.0, angles=[0, 1, 2]
        )


def test_no_return_zero_reading_is_no_obstacle_and_does_not_stop_the_chair() -> None:
    # A Scan handed raw readings (not through from_readings): 0.0 is a driver's "no echo"
    angles = np.radians(np.arange(-90.0, 90.5, 0.5))
    ranges = np.full(len(angles), 3.0)
    ranges[180] = 0.0  # straight ahead, "no return"
    ranges[10] = 200.0  # beyond range_max
    scan = Scan(angles, ranges, (0.0, 0.0, 0.0), 0.05, 8.0)
    pts = scan.obstacle_points()
    assert len(pts) == len(angles) - 2
    assert np.hypot(*pts.T).min() == pytest.approx(3.0)
    assert len(scan.points()) == len(angles) - 2
    chair = ChairParams()
    tick = build_tick(q=(0.0, 0.0), theta=0.0, chair=chair, stick=(1.0, 0.0), returns=pts)
    assert "return_inside" not in tick.flags
    for coordinator in (QPCoordinator(chair=chair), PaperCoordinator(chair=chair)):
        assert coordinator.decide(tick).mode != Mode.STOPPED


def test_build_tick_takes_the_users_velocity_unclipped() -> None:
    chair = ChairParams(d=0.2, v_max=0.8)
    theta = 0.7
    tick = build_tick(q=(1.0, 1.0), theta=theta, chair=chair, user_nu=(2.0, 0.5))
    assert tick.u_h is not None
    np.testing.assert_allclose(tick.u_h, J(theta, 0.2) @ np.array([2.0, 0.5]))  # not clipped
    assert tick.flags == ()
    tick = build_tick(q=(1.0, 1.0), theta=theta, chair=chair, user_u=(0.3, -0.1))
    assert tick.u_h is not None
    np.testing.assert_allclose(tick.u_h, np.array([0.3, -0.1]))
    tick = build_tick(q=(1.0, 1.0), theta=theta, chair=chair, user_nu=(math.nan, 0.0))
    assert tick.u_h is None
    assert tick.flags == ("user_invalid",)
    with pytest.raises(ValueError, match="one of"):
        build_tick(q=(0, 0), theta=0.0, chair=chair, stick=(1, 0), user_nu=(0.1, 0.0))


def test_a_command_changed_only_by_the_limits_is_limited() -> None:
    chair = ChairParams()  # a_max = 1 m/s², so 0.05 m/s per 0.05 s tick
    qp = QPCoordinator(chair=chair, speed_limits=True, stop_rule="none", barrier_gain=1.5)
    tick = build_tick(q=(0, 0), theta=0.0, chair=chair, user_nu=(0.4, 0.0), dt=0.05)
    decision = qp.decide(tick)
    np.testing.assert_allclose(decision.nu, [0.05, 0.0], atol=1e-9)
    assert decision.mode == Mode.LIMITED
    assert decision.active == ("acceleration",)
    fast = build_tick(
        q=(0, 0), theta=0.0, chair=chair, user_nu=(1.2, 0.0), nu_prev=(0.8, 0.0), dt=0.05
    )
    decision = qp.decide(fast)
    np.testing.assert_allclose(decision.nu, [0.8, 0.0], atol=1e-9)
    assert decision.mode == Mode.LIMITED
    within = build_tick(q=(0, 0), theta=0.0, chair=chair, user_nu=(0.02, 0.0), dt=0.05)
    assert qp.decide(within).mode == Mode.MANUAL


def test_obstacle_outranks_limited() -> None:
    chair = ChairParams()
    qp = QPCoordinator(chair=chair, speed_limits=True, stop_rule="none", barrier_gain=1.5)
    tick = build_tick(
        q=(0, 0), theta=0.0, chair=chair, user_nu=(0.4, 0.0), returns=[(0.41, 0.0)], dt=0.05
    )
    assert qp.decide(tick).mode == Mode.OBSTACLE_PROJECTED


def test_axle_from_sensor() -> None:
    chair = ChairParams(d=0.1, laser_offset=0.2)
    pose, q = axle_from_sensor((1.0, 1.0, math.pi / 2), chair)
    np.testing.assert_allclose(pose, [1.0, 0.8, math.pi / 2], atol=1e-12)
    np.testing.assert_allclose(q, [1.0, 0.9], atol=1e-12)
    # a full mount: 0.2 ahead, 0.1 left, yawed 0.3 rad; the sensor is where the mount puts it
    pose, q = axle_from_sensor((2.0, -1.0, 0.4), chair, (0.2, 0.1, 0.3))
    c, s = math.cos(pose[2]), math.sin(pose[2])
    np.testing.assert_allclose(
        [pose[0] + c * 0.2 - s * 0.1, pose[1] + s * 0.2 + c * 0.1], [2.0, -1.0], atol=1e-12
    )
    assert pose[2] == pytest.approx(0.1)
    np.testing.assert_allclose(q, pose[:2] + 0.1 * np.array([c, s]), atol=1e-12)
