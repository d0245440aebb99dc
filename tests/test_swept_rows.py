"""Obstacle rows protect the whole disc over the tick, turning at the ω limit (brute force)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qpshare.control.builder import build_tick
from qpshare.control.chair import ChairParams, integrate
from qpshare.control.constraints import ObstacleConstraint

CHAIR = ChairParams()
DT = 0.05


def _swept_clearance(
    pose: np.ndarray, nu: np.ndarray, point: np.ndarray, dt: float, steps: int = 200
) -> float:
    """Smallest distance of the point from the disc round q along the executed arc [m]."""
    d = CHAIR.d
    best = math.inf
    for s in np.linspace(0.0, dt, steps + 1):
        x, y, th = integrate(pose, nu, float(s))
        q = np.array([x + d * math.cos(th), y + d * math.sin(th)])
        best = min(best, float(np.hypot(*(point - q))) - CHAIR.radius)
    return best


@pytest.mark.parametrize("gain", [0.0, 1.5])
def test_every_admitted_command_keeps_the_disc_off_the_return(gain: float) -> None:
    """Random returns and random commands within the limits: whatever the rows admit keeps the
    swept clearance at least ``c − b t`` during the tick (brute-force sweep of the disc)."""
    rows = ObstacleConstraint(CHAIR, 0.5, gain, sweep=0.1)
    rng = np.random.default_rng(1)
    checked = 0
    for _ in range(3000):
        theta = float(rng.uniform(-math.pi, math.pi))
        pose = np.array([0.0, 0.0, theta])
        q = np.array([CHAIR.d * math.cos(theta), CHAIR.d * math.sin(theta)])
        bearing = float(rng.uniform(-math.pi, math.pi))
        c = float(rng.uniform(0.0, 0.3))
        n = np.array([math.cos(bearing), math.sin(bearing)])
        point = q + (CHAIR.radius + c) * n
        nu = np.array(
            [rng.uniform(-CHAIR.v_max, CHAIR.v_max), rng.choice([-1.0, 1.0]) * CHAIR.omega_max]
        )
        if rng.random() < 0.3:
            nu[1] = rng.uniform(-CHAIR.omega_max, CHAIR.omega_max)
        u = np.array([[math.cos(theta), -CHAIR.d * math.sin(theta)],
                      [math.sin(theta), CHAIR.d * math.cos(theta)]]) @ nu  # fmt: skip
        hs = rows.rows_from(n.reshape(1, 2), np.array([c]), dt=DT)
        assert hs is not None and len(hs) == 2
        if np.any(hs.residual(u) > 0.0):
            continue
        checked += 1
        b = gain * (c - rows.c_min) if gain > 0.0 else 0.0
        swept = _swept_clearance(pose, nu, point, DT)
        assert swept >= c - max(b, 0.0) * DT - 1e-12, (theta, bearing, c, nu)
    assert checked > 500


def test_the_single_row_of_q_lets_the_rim_sweep_into_a_return_beside_it() -> None:
    """Why two rows: tangent to a return on its left, turning left at ω_max, ``n·u = 0``
    satisfies the one-row rule yet the disc comes closer than it started."""
    pose = np.array([0.0, 0.0, 0.0])
    q = np.array([CHAIR.d, 0.0])
    c = 0.05
    nu = np.array([0.05, CHAIR.omega_max])
    u = np.array([nu[0], CHAIR.d * nu[1]])  # J(0) ν
    tangent = u / np.hypot(*u)
    n = np.array([-tangent[1], tangent[0]])  # the return lies on the side the chair turns to
    point = q + (CHAIR.radius + c) * n
    one = ObstacleConstraint(CHAIR, 0.5, 0.0, sweep=0.0).rows_from(n.reshape(1, 2), np.array([c]))
    two = ObstacleConstraint(CHAIR, 0.5, 0.0, sweep=0.1).rows_from(
        n.reshape(1, 2), np.array([c]), DT
    )
    assert one is not None and two is not None
    assert np.all(one.residual(u) <= 1e-12)
    assert _swept_clearance(pose, nu, point, DT) < c - 1e-4
    assert np.any(two.residual(u) > 0.0)


def test_rows_of_a_tick_cover_its_length() -> None:
    rows = ObstacleConstraint(CHAIR, 0.5, 1.5, sweep=0.0)
    tick = build_tick(q=(0.0, 0.0), theta=0.0, chair=CHAIR, returns=[[0.5, 0.0]], dt=0.2)
    hs = rows.rows(tick)
    assert hs is not None and len(hs) == 2
    assert rows.turn(0.2) == pytest.approx(0.2 * CHAIR.omega_max)
    assert ObstacleConstraint(CHAIR).turn(0.05) == 0.0  # the paper's rows, as in the paper
    assert ObstacleConstraint(CHAIR, barrier_gain=1.5).turn(0.05) == pytest.approx(0.12)
    with pytest.raises(ValueError, match="sweep"):
        ObstacleConstraint(CHAIR, sweep=1.0)
