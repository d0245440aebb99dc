from __future__ import annotations

import math

import numpy as np
import pytest

from qpshare.control.chair import ChairParams, ChairState, J, J_inv, apply_limits, integrate


def test_j_times_its_inverse_is_identity() -> None:
    rng = np.random.default_rng(0)
    for _ in range(500):
        theta, d = rng.uniform(-10, 10), rng.uniform(0.01, 2.0) * rng.choice([-1, 1])
        np.testing.assert_allclose(J(theta, d) @ J_inv(theta, d), np.eye(2), atol=1e-12)
        np.testing.assert_allclose(J_inv(theta, d) @ J(theta, d), np.eye(2), atol=1e-12)


def test_q_velocity_is_j_nu() -> None:
    # q = axle + d (cos θ, sin θ); differentiate numerically along the exact motion
    d, dt = 0.25, 1e-6
    rng = np.random.default_rng(1)
    for _ in range(50):
        pose = rng.uniform(-3, 3, 3)
        nu = rng.uniform(-1, 1, 2)
        a = ChairState(*pose).q(d)
        b = ChairState(*integrate(pose, nu, dt)).q(d)
        np.testing.assert_allclose((b - a) / dt, J(pose[2], d) @ nu, atol=1e-5)


def _euler(pose: np.ndarray, nu: np.ndarray, dt: float, n: int) -> np.ndarray:
    x, y, th = pose
    h = dt / n
    for _ in range(n):
        x += h * nu[0] * math.cos(th)
        y += h * nu[0] * math.sin(th)
        th += h * nu[1]
    return np.array([x, y, math.atan2(math.sin(th), math.cos(th))])


def test_exact_integration_matches_fine_euler() -> None:
    rng = np.random.default_rng(2)
    for _ in range(20):
        pose = rng.uniform(-3, 3, 3)
        nu = np.array([rng.uniform(-1, 1), rng.choice([0.0, 1e-12, rng.uniform(-2, 2)])])
        dt = rng.uniform(0.01, 1.0)
        exact = integrate(pose, nu, dt)
        euler = _euler(pose, nu, dt, 200_000)
        np.testing.assert_allclose(exact[:2], euler[:2], atol=2e-5)
        assert abs(math.remainder(exact[2] - euler[2], 2 * math.pi)) < 2e-5


def test_a_full_turn_closes_the_circle() -> None:
    pose = np.array([1.0, 2.0, 0.3])
    out = integrate(pose, (0.5, 2 * math.pi), 1.0)
    np.testing.assert_allclose(out, pose, atol=1e-12)


def test_limits_clip_speed_and_acceleration() -> None:
    p = ChairParams()
    out = apply_limits((5.0, -9.0), (0.0, 0.0), p, 0.05)
    np.testing.assert_allclose(out, [p.a_max * 0.05, -p.alpha_max * 0.05])
    out = apply_limits((5.0, -9.0), (p.v_max, -p.omega_max), p, 10.0)
    np.testing.assert_allclose(out, [p.v_max, -p.omega_max])


def test_chair_params_are_validated() -> None:
    with pytest.raises(ValueError, match="d"):
        ChairParams(d=0.0)
    with pytest.raises(ValueError, match="radius"):
        ChairParams(radius=float("nan"))
    state = ChairState.from_q((1.0, 2.0), 0.5, 0.25)
    np.testing.assert_allclose(state.q(0.25), [1.0, 2.0])
