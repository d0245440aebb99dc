"""Issue 11, item 3: value faults give a flag, programming errors an InputError naming the field."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from qpshare import InputError, QPShareError
from qpshare.control.builder import build_tick
from qpshare.control.chair import ChairParams, apply_limits
from qpshare.control.coordinators import PaperCoordinator, QPCoordinator
from qpshare.control.scan import Scan
from qpshare.control.sensing import SensorPolicy
from qpshare.control.tick import Agent, Mode, Tick

CHAIR = ChairParams()
BASE: dict[str, Any] = {"q": (1.0, 2.0), "theta": 0.3, "chair": CHAIR}
A = np.linspace(-1.0, 1.0, 11)


def _scan(**kw: Any) -> Scan:
    args: dict[str, Any] = {
        "angles": A,
        "ranges": np.full(11, 2.0),
        "origin": (0.0, 0.0, 0.0),
        "range_min": 0.05,
        "range_max": 8.0,
    }
    return Scan(**(args | kw))


def test_input_error_is_a_qpshare_error_and_a_value_error() -> None:
    assert issubclass(InputError, QPShareError) and issubclass(InputError, ValueError)


PROGRAMMING_ERRORS: list[tuple[dict[str, Any], str]] = [
    ({"q": (1.0, 2.0, 3.0)}, "q"),
    ({"q": "here"}, "q"),
    ({"theta": "north"}, "theta"),
    ({"theta": None}, "theta"),
    ({"chair": None}, "chair"),
    ({"stick": (1.0,)}, "stick"),
    ({"stick": [[1.0, 0.0], [0.0, 1.0]]}, "stick"),
    ({"gradient": np.zeros(3)}, "gradient"),
    ({"goal_speed": math.nan}, "goal_speed"),
    ({"goal_speed": math.inf}, "goal_speed"),
    ({"goal_speed": -0.1}, "goal_speed"),
    ({"goal_speed": "fast"}, "goal_speed"),
    ({"returns": np.zeros((4, 3))}, "returns"),
    ({"returns": np.zeros(6)}, "returns"),
    ({"returns": [[1.0, 2.0], [3.0]]}, "returns"),
    ({"nu_prev": (0.0,)}, "nu_prev"),
    ({"dt": -0.05}, "dt"),
    ({"dt": 0.0}, "dt"),
    ({"dt": math.nan}, "dt"),
    ({"time": math.inf}, "time"),
    ({"scans": "laser"}, "scans"),
    ({"scans": [np.zeros(3)]}, "scans"),
    ({"agents": ["friend"]}, "agents"),
    ({"stick": (0.5, 0.0), "stick_stamp": "now"}, "stick_stamp"),
]


@pytest.mark.parametrize(("kw", "name"), PROGRAMMING_ERRORS)
def test_programming_errors_raise_input_error_naming_the_argument(
    kw: dict[str, Any], name: str
) -> None:
    with pytest.raises(InputError, match=name):
        build_tick(**(BASE | kw))


SCAN_ERRORS: list[tuple[dict[str, Any], str]] = [
    ({"angles": np.linspace(-1.0, 1.0, 10)}, "10 angles but 11 ranges"),
    ({"ranges": np.full(361, 2.0)}, "11 angles but 361 ranges"),
    ({"ranges": np.zeros((11, 2))}, "Scan.ranges"),
    ({"angles": A + np.array([math.nan] + [0.0] * 10)}, "Scan.angles"),
    ({"origin": (0.0, 0.0)}, "Scan.origin"),
    ({"origin": 3.0}, "Scan.origin"),
    ({"range_min": -1.0}, "range_min"),
    ({"range_min": 9.0}, "range_min"),
    ({"range_max": math.nan}, "range_max"),
    ({"stamp": "now"}, "Scan.stamp"),
]


@pytest.mark.parametrize(("kw", "match"), SCAN_ERRORS)
def test_a_malformed_scan_raises_input_error(kw: dict[str, Any], match: str) -> None:
    with pytest.raises(InputError, match=match):
        _scan(**kw)


def test_a_scan_carries_a_stamp_and_keeps_sensor_values_for_the_tick_builder() -> None:
    assert _scan().stamp == 0.0
    assert _scan(stamp=3.5).stamp == 3.5
    # values that a sensor or an estimator controls are not programming errors
    _scan(origin=(math.nan, 0.0, 0.0))
    _scan(ranges=np.full(11, math.nan), stamp=math.nan)
    with pytest.raises(TypeError):
        Scan(A, np.ones(11), (0.0, 0.0, 0.0), 0.05, 8.0, 1.0)  # type: ignore[call-arg]


VALUE_FAULTS: list[tuple[dict[str, Any], str]] = [
    ({"q": (math.nan, 0.0)}, "pose_invalid"),
    ({"q": (0.0, math.inf)}, "pose_invalid"),
    ({"theta": math.nan}, "pose_invalid"),
    ({"theta": -math.inf}, "pose_invalid"),
    ({"nu_prev": (math.nan, 0.0)}, "odometry_invalid"),
    ({"stick": (math.nan, 0.0)}, "stick_invalid"),
    ({"stick": (math.inf, 0.0)}, "stick_invalid"),
    ({"stick": (1e308, -1e308)}, "stick_clipped"),
    ({"gradient": (math.nan, 1.0)}, "gradient_invalid"),
    ({"gradient": (5e-324, 0.0)}, "at_goal"),
    ({"gradient": (1e-310, -1e-310)}, "at_goal"),
    ({"gradient": (0.0, 0.0)}, "at_goal"),
    ({"goal_speed": 1e308, "gradient": (1.0, 0.0)}, "goal_speed_clipped"),
    ({"returns": [[math.nan, 0.0], [3.0, 3.0]]}, "returns_dropped"),
    ({"scans": [_scan(ranges=np.full(11, math.nan))]}, "scan_failed"),
    ({"scans": _scan(origin=(0.0, math.inf, 0.0))}, "scan_failed"),
    ({"scans": _scan(stamp=math.nan)}, "scan_stale"),
    ({"stick": (0.5, 0.0), "stick_stamp": math.nan}, "stick_stale"),
    ({"agents": [Agent("friend", np.array([math.nan, 0.0]))]}, "agents_dropped"),
]


@pytest.mark.parametrize(("kw", "flag"), VALUE_FAULTS)
def test_value_faults_give_a_flag_and_a_safe_decision(kw: dict[str, Any], flag: str) -> None:
    tick = build_tick(**(BASE | kw))
    assert flag in tick.flags
    for c in (PaperCoordinator(), QPCoordinator(), QPCoordinator(speed_limits=True)):
        d = c.decide(tick)
        assert np.all(np.isfinite(d.u)) and np.all(np.isfinite(d.nu)) and flag in d.flags
        if tick.faults:
            assert d.mode == Mode.FAULT and not np.any(d.u)


def test_huge_and_tiny_gradients_scale_to_the_goal_speed() -> None:
    for g in [(1e308, 1e308), (-1e300, 3e299), (1e-300, 0.0), (3e-160, -4e-160), (3.0, 4.0)]:
        tick = build_tick(**BASE, gradient=g, goal_speed=0.5)
        assert tick.grad_phi is not None and np.all(np.isfinite(tick.grad_phi))
        assert math.hypot(*tick.grad_phi) == pytest.approx(0.5, rel=1e-12)
        np.testing.assert_allclose(tick.grad_phi / 0.5, np.asarray(g) / math.hypot(*g))


def test_a_tick_with_a_failed_pose_is_at_the_origin_and_flagged() -> None:
    tick = build_tick(**(BASE | {"q": (math.nan, 1.0)}), stick=(1.0, 0.0))
    assert tick.faults == ("pose_invalid",)
    assert np.all(tick.q == 0.0) and tick.theta == 0.0
    # a Tick made by hand must be clean
    with pytest.raises(InputError, match="finite"):
        Tick(np.array([math.nan, 0.0]), 0.0)
    with pytest.raises(InputError, match="obstacles"):
        Tick(np.zeros(2), 0.0, obstacles=np.zeros((3, 3)))


def test_sensor_policy_and_limits_are_validated() -> None:
    with pytest.raises(InputError, match="stick_timeout"):
        SensorPolicy(stick_timeout=0.0)
    with pytest.raises(InputError, match="max_invalid"):
        SensorPolicy(max_invalid=1.0)
    with pytest.raises(InputError, match="dt"):
        apply_limits((0.0, 0.0), (0.0, 0.0), CHAIR, -0.1)
    with pytest.raises(InputError, match="time_budget"):
        QPCoordinator(time_budget=0.0)
