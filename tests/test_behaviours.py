"""Behaviours as barrier constraints: rows, symbolic forms, wall fitting, slack, priority."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
import qpsolvers

from qpshare.control.behaviours import (
    BarrierBehaviour,
    CorridorCentering,
    DistanceBand,
    Formation,
    fit_walls,
)
from qpshare.control.builder import build_tick
from qpshare.control.chair import ChairParams
from qpshare.control.constraints import HalfSpaces
from qpshare.control.coordinators import QPCoordinator
from qpshare.control.solvers import SlackQP, make_backend
from qpshare.control.symbolic import SymbolicConstraint
from qpshare.control.tick import Agent, Mode, Tick
from qpshare.planning.builtin_maps import corridor_doorway
from qpshare.sim.sensors import Laser
from qpshare.sim.world import World

RNG_SEED = 20261213


def _corridor_points(
    rng: np.random.Generator, q: np.ndarray, theta: float, left: float, right: float
) -> np.ndarray:
    """Returns along two walls parallel to the heading, ``left`` and ``right`` of q [m]."""
    h = np.array([math.cos(theta), math.sin(theta)])
    n = np.array([-h[1], h[0]])
    s = np.linspace(-1.5, 1.5, 40)
    walls = [q + np.outer(s, h) + left * n, q + np.outer(s, h) - right * n]
    return np.vstack(walls) + rng.normal(0.0, 0.005, (80, 2))


def _random_tick(rng: np.random.Generator) -> Tick:
    q = rng.uniform(-3.0, 3.0, 2)
    theta = float(rng.uniform(-math.pi, math.pi))
    agents = tuple(
        Agent(
            name,
            q + rng.uniform(-2.5, 2.5, 2),
            rng.normal(0.0, 0.5, 2),
            float(rng.uniform(-math.pi, math.pi)),
            float(rng.normal(0.0, 0.5)),
        )
        for name in ("carer", "leader")
    )
    pts = _corridor_points(
        rng, q, theta, float(rng.uniform(0.5, 1.2)), float(rng.uniform(0.5, 1.2))
    )
    return Tick(q, theta, obstacles=pts, agents=agents)


BEHAVIOURS: list[BarrierBehaviour] = [
    DistanceBand("carer", 0.9, 2.0, gain=1.3),
    Formation("leader", (-1.1, -0.45), 0.3, "leader", gain=0.7),
    Formation("leader", (0.5, 1.0), 0.4, "world"),
    CorridorCentering(0.15, gain=2.0),
]


@pytest.mark.parametrize("behaviour", BEHAVIOURS, ids=lambda b: f"{type(b).__name__}")
def test_gradient_and_rate_match_finite_differences(behaviour: BarrierBehaviour) -> None:
    rng = np.random.default_rng(RNG_SEED)
    eps = 1e-6
    for _ in range(100):
        tick = _random_tick(rng)
        params = behaviour.parameters(tick)
        assert params is not None
        p, p_dot = params
        g, grad, dg_dt = behaviour.evaluate(tick.q, p, p_dot)
        for axis in range(2):
            e = np.zeros(2)
            e[axis] = eps
            fd = (
                behaviour.evaluate(tick.q + e, p, p_dot)[0]
                - behaviour.evaluate(tick.q - e, p, p_dot)[0]
            ) / (2 * eps)
            np.testing.assert_allclose(grad[:, axis], fd, atol=1e-6)
        fd_t = (
            behaviour.evaluate(tick.q, p + eps * p_dot, p_dot)[0]
            - behaviour.evaluate(tick.q, p - eps * p_dot, p_dot)[0]
        ) / (2 * eps)
        np.testing.assert_allclose(dg_dt, fd_t, atol=1e-6)
        rows = behaviour.rows(tick)
        assert rows is not None
        np.testing.assert_allclose(rows.G, grad, atol=0)
        np.testing.assert_allclose(rows.h, -behaviour.gain * g - dg_dt, atol=1e-15)
        assert set(rows.labels) == {behaviour.name} and np.all(rows.soft)


@pytest.mark.parametrize("behaviour", BEHAVIOURS, ids=lambda b: f"{type(b).__name__}")
def test_rows_are_the_barrier_condition_along_a_motion(behaviour: BarrierBehaviour) -> None:
    """A velocity that meets the rows makes ġ <= −α g, with ġ by finite differences in time."""
    rng = np.random.default_rng(RNG_SEED + 1)
    dt = 1e-6
    checked = 0
    for _ in range(200):
        tick = _random_tick(rng)
        rows = behaviour.rows(tick)
        params = behaviour.parameters(tick)
        assert rows is not None and params is not None
        p, p_dot = params
        u = rng.normal(0.0, 0.6, 2)
        if np.any(rows.residual(u) > 0):
            continue
        checked += 1
        g0 = behaviour.evaluate(tick.q, p, p_dot)[0]
        g1 = behaviour.evaluate(tick.q + dt * u, p + dt * p_dot, p_dot)[0]
        assert np.all((g1 - g0) / dt <= -behaviour.gain * g0 + 1e-5)
    assert checked > 20


@pytest.mark.parametrize("behaviour", BEHAVIOURS, ids=lambda b: f"{type(b).__name__}")
def test_symbolic_form_gives_the_same_rows(behaviour: BarrierBehaviour) -> None:
    symbolic = behaviour.symbolic()
    assert isinstance(symbolic, SymbolicConstraint)
    rng = np.random.default_rng(RNG_SEED + 2)
    for _ in range(300):
        tick = _random_tick(rng)
        hand, auto = behaviour.rows(tick), symbolic.rows(tick)
        assert hand is not None and auto is not None
        np.testing.assert_allclose(auto.G, hand.G, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(auto.h, hand.h, rtol=1e-12, atol=1e-12)
        assert auto.labels == hand.labels
        np.testing.assert_array_equal(auto.weight, hand.weight)


def test_a_new_symbolic_constraint_against_its_closed_form() -> None:
    """The README's kind of example: stay inside a disc around a point that moves."""
    q, p = ca.SX.sym("q", 2), ca.SX.sym("p", 2)
    radius = 1.5
    disc = SymbolicConstraint(
        "stay_near",
        ca.sumsqr(q - p) - radius**2,
        q,
        p,
        lambda tick: (np.array([1.0, 2.0]) + 0.3 * tick.time, np.full(2, 0.3)),
        gain=2.0,
    )
    rng = np.random.default_rng(RNG_SEED + 3)
    for _ in range(100):
        t = float(rng.uniform(0, 10))
        tick = Tick(rng.uniform(-3, 3, 2), 0.0, time=t)
        rows = disc.rows(tick)
        assert rows is not None
        c = np.array([1.0, 2.0]) + 0.3 * t
        e = tick.q - c
        np.testing.assert_allclose(rows.G[0], 2 * e, atol=1e-12)
        np.testing.assert_allclose(
            rows.h[0], -2.0 * (e @ e - radius**2) + 2 * e @ np.full(2, 0.3), atol=1e-12
        )


def test_symbolic_constraint_rejects_bad_definitions() -> None:
    q, p, z = ca.SX.sym("q", 2), ca.SX.sym("p", 2), ca.SX.sym("z")
    with pytest.raises(ValueError, match="depend on q and p only"):
        SymbolicConstraint("free", q[0] + z, q)
    with pytest.raises(ValueError, match="2-vector symbol"):
        SymbolicConstraint("shape", q[0], ca.SX.sym("q", 3))
    with pytest.raises(ValueError, match="needs bind"):
        SymbolicConstraint("unbound", ca.norm_2(q - p), q, p)
    bad = SymbolicConstraint("bad", ca.norm_2(q - p), q, p, lambda tick: (np.zeros(3), np.zeros(3)))
    with pytest.raises(ValueError, match="expected"):
        bad.rows(Tick(np.zeros(2), 0.0))


def test_behaviours_do_not_apply_without_their_agent_or_corridor() -> None:
    tick = Tick(np.zeros(2), 0.0)
    for b in BEHAVIOURS:
        assert b.rows(tick) is None
        assert b.symbolic().rows(tick) is None


def test_nan_agent_is_dropped_and_its_behaviour_does_not_apply() -> None:
    chair = ChairParams()
    bad = Agent("carer", np.array([np.nan, 1.0]), np.zeros(2))
    good = Agent("leader", np.array([1.0, 1.0]), np.zeros(2))
    tick = build_tick(q=(0, 0), theta=0.0, chair=chair, agents=(bad, good))
    assert "agents_dropped" in tick.flags
    assert tick.agent("carer") is None and tick.agent("leader") is not None
    assert DistanceBand("carer", 0.9, 2.0).rows(tick) is None


@pytest.mark.parametrize("theta", [0.0, 0.7, -2.0])
def test_fit_walls_recovers_a_synthetic_corridor(theta: float) -> None:
    rng = np.random.default_rng(RNG_SEED + 4)
    q = np.array([1.0, -2.0])
    walls = fit_walls(_corridor_points(rng, q, theta, 0.7, 1.1), q, theta)
    assert walls is not None
    left, right = walls.distances(q)
    assert left == pytest.approx(0.7, abs=0.01) and right == pytest.approx(1.1, abs=0.01)


def test_fit_walls_finds_no_corridor_in_the_open_or_beside_one_wall() -> None:
    rng = np.random.default_rng(RNG_SEED + 5)
    q = np.zeros(2)
    assert fit_walls(np.zeros((0, 2)), q, 0.0) is None
    one_side = _corridor_points(rng, q, 0.0, 0.8, 0.8)[:40]
    assert fit_walls(one_side, q, 0.0) is None
    across = _corridor_points(rng, q, math.pi / 2, 0.8, 0.8)  # walls across the heading
    assert fit_walls(across, q, 0.0) is None


def test_fit_walls_on_a_laser_scan_of_the_built_in_corridor() -> None:
    """The corridor of ``corridor_doorway`` runs along x between y = 2.0 and 3.8 m."""
    world = World(corridor_doorway())
    laser = Laser(noise_std=0.01)
    rng = np.random.default_rng(RNG_SEED + 6)
    chair = ChairParams()
    for y, theta in ((2.9, 0.0), (2.6, 0.1), (3.2, -0.15)):
        pose = np.array([3.0, y, theta])
        q = pose[:2] + chair.d * np.array([math.cos(theta), math.sin(theta)])
        pts = laser.scan(world, pose, 0.0, rng).obstacle_points()
        walls = fit_walls(pts, q, theta, window=1.0)
        assert walls is not None
        left, right = walls.distances(q)
        assert left == pytest.approx(3.8 - q[1], abs=0.02)
        assert right == pytest.approx(q[1] - 2.0, abs=0.02)


def _lifted_reference(
    G: np.ndarray, h: np.ndarray, w: np.ndarray, r: np.ndarray, rho: float
) -> np.ndarray:
    """The slack problem written out for quadprog: variables (u, s) with s >= 0."""
    soft = np.flatnonzero(np.isfinite(w))
    k = len(soft)
    P = np.diag(np.concatenate([np.ones(2), np.full(k, rho)]))
    c = np.concatenate([-r, w[soft]])
    A = np.zeros((len(h) + k, 2 + k))
    A[: len(h), :2] = G
    A[soft, 2 + np.arange(k)] = -1.0
    A[len(h) :, 2:] = -np.eye(k)
    b = np.concatenate([h, np.zeros(k)])
    x = qpsolvers.solve_qp(P, c, A, b, solver="quadprog")
    assert x is not None
    return np.asarray(x)


def test_slack_qp_matches_quadprog_on_conflicting_rows() -> None:
    rng = np.random.default_rng(RNG_SEED + 7)
    solver = SlackQP()
    conflicts = 0
    for _ in range(300):
        m_hard, m_soft = int(rng.integers(1, 6)), int(rng.integers(1, 5))
        G = rng.normal(size=(m_hard + m_soft, 2))
        G /= np.linalg.norm(G, axis=1, keepdims=True)
        h = np.concatenate([rng.uniform(0.0, 0.5, m_hard), rng.uniform(-1.0, 0.3, m_soft)])
        w = np.concatenate([np.full(m_hard, np.inf), rng.uniform(5.0, 50.0, m_soft)])
        r = rng.normal(0.0, 1.0, 2)
        res = solver.solve(G, h, w, r)
        assert res.status == "optimal"
        x = _lifted_reference(G, h, w, r, solver.rho)
        np.testing.assert_allclose(res.u, x[:2], atol=1e-6)
        np.testing.assert_allclose(res.slack[m_hard:], x[2:], atol=1e-6)
        assert np.all(G[:m_hard] @ res.u <= h[:m_hard] + 1e-9)
        conflicts += bool(np.any(res.slack > 1e-6))
    assert conflicts > 50


def test_slack_is_zero_and_the_answer_exact_when_the_rows_can_all_be_met() -> None:
    rng = np.random.default_rng(RNG_SEED + 8)
    exact = make_backend("exact")
    solver = SlackQP()
    for _ in range(300):
        G = rng.normal(size=(5, 2))
        G /= np.linalg.norm(G, axis=1, keepdims=True)
        h = rng.uniform(0.05, 0.5, 5)  # the origin is strictly inside: every row can be met
        w = np.array([np.inf, np.inf, 1e3, 1e3, 1e3])
        r = rng.normal(0.0, 1.0, 2)
        res = solver.solve(G, h, w, r)
        np.testing.assert_allclose(res.u, exact.solve(G, h, r).u, atol=1e-9)
        assert np.all(res.slack < 1e-9)


def _band_tick(obstacle_x: float) -> Tick:
    """The carer is ahead and far; an obstacle stands between them and the chair."""
    chair = ChairParams()
    pts = np.array([[obstacle_x, y] for y in np.linspace(-0.6, 0.6, 25)])
    carer = Agent("carer", np.array([3.5, 0.0]), np.array([0.5, 0.0]))
    return build_tick(
        q=(0.0, 0.0), theta=0.0, chair=chair, stick=(0.0, 0.0), returns=pts, agents=(carer,)
    )


def test_obstacle_rows_keep_priority_and_the_behaviour_reports_its_slack() -> None:
    band = DistanceBand("carer", 0.9, 2.0, gain=1.0)
    coordinator = QPCoordinator(stop_rule="none", barrier_gain=1.5, behaviours=(band,))
    tick = _band_tick(0.5)  # clearance 0.15 m: the obstacle row forbids closing on the carer
    decision = coordinator.decide(tick)
    problem = coordinator.build(tick)
    hard = problem.rows.select(~problem.rows.soft)
    assert np.all(hard.residual(decision.u) <= 1e-9)
    assert decision.slack["companion"] > 0.1
    assert "companion" in decision.active and "obstacle" in decision.active
    assert decision.solver.backend == "daqp-slack"
    free = coordinator.decide(_band_tick(5.0))  # the obstacle is out of the way
    assert free.slack == {}
    assert "companion" in free.active and free.mode is Mode.BEHAVIOUR
    assert free.u[0] > 0.3  # the band drags the chair toward the carer


def test_the_goal_row_gives_way_to_a_behaviour() -> None:
    chair = ChairParams()
    band = DistanceBand("carer", 0.9, 2.0)
    coordinator = QPCoordinator(stop_rule="none", behaviours=(band,))
    # the carer walks away behind the chair; the goal lies ahead
    carer = Agent("carer", np.array([-2.2, 0.0]), np.array([-0.5, 0.0]))
    tick = build_tick(q=(0, 0), theta=0.0, chair=chair, gradient=(-1.0, 0.0), agents=(carer,))
    decision = coordinator.decide(tick)
    assert "goal" in decision.solver.relaxed
    assert decision.slack == {}
    assert decision.u[0] < 0.0


def _driven_tick(
    rng: np.random.Generator, base: Tick, extra: np.ndarray, nu_prev: np.ndarray
) -> Tick:
    """A random tick's agents and returns plus more returns, a random stick and gradient."""
    return build_tick(
        q=base.q,
        theta=base.theta,
        chair=ChairParams(),
        stick=rng.uniform(-1, 1, 2),
        gradient=rng.normal(size=2),
        returns=np.vstack([base.obstacles, extra]),
        nu_prev=nu_prev,
        agents=base.agents,
    )


def test_the_qp_is_feasible_or_says_why_on_random_ticks() -> None:
    rng = np.random.default_rng(RNG_SEED + 9)
    chair = ChairParams()
    coordinator = QPCoordinator(
        stop_rule="none", barrier_gain=1.5, speed_limits=True, behaviours=tuple(BEHAVIOURS)
    )
    stopped = gave_way = 0
    for _ in range(400):
        base = _random_tick(rng)
        angles = rng.uniform(0, 2 * np.pi, 12)
        ring = (chair.radius + rng.uniform(0.02, 0.6, (12, 1))) * np.stack(
            [np.cos(angles), np.sin(angles)], 1
        )
        tick = _driven_tick(
            rng, base, base.q + ring[: rng.integers(0, 12)], rng.uniform(-0.5, 0.5, 2)
        )
        decision = coordinator.decide(tick)
        if decision.solver.status != "optimal":
            assert decision.mode is Mode.STOPPED and decision.solver.fallback == "stop"
            assert decision.solver.status == "infeasible"
            assert not np.any(decision.u)
            stopped += 1
            continue
        problem = coordinator.build(tick)
        kept = [
            kind
            for kind in ("obstacle", "speed", "acceleration", "goal")
            if kind not in decision.solver.relaxed
        ]
        rows = problem.rows
        hard = rows.select(np.isin(np.asarray(rows.labels), kept) & ~rows.soft)
        assert np.all(hard.residual(decision.u) <= 1e-7 * (1 + np.abs(hard.h)))
        gave_way += bool(decision.slack)
    assert gave_way > 20 and stopped < 40


def test_halfspaces_weights() -> None:
    rows = HalfSpaces(np.eye(2), np.ones(2), ("a", "b"), np.array([np.inf, 5.0]))
    np.testing.assert_array_equal(rows.soft, [False, True])
    assert np.all(np.isinf(HalfSpaces(np.eye(2), np.ones(2), ("a", "b")).weight))
    with pytest.raises(ValueError, match="weight"):
        HalfSpaces(np.eye(2), np.ones(2), ("a", "b"), np.array([1.0, -1.0]))


def test_decisions_are_the_slack_problem_s_optimum_on_random_ticks() -> None:
    """Fast path (all rows hard, multipliers within the weights) or SlackQP: the same optimum."""
    rng = np.random.default_rng(RNG_SEED + 10)
    coordinator = QPCoordinator(stop_rule="none", barrier_gain=1.5, behaviours=tuple(BEHAVIOURS))
    reference = SlackQP()
    fast = lifted = 0
    for _ in range(400):
        base = _random_tick(rng)
        tick = _driven_tick(rng, base, base.q + rng.uniform(-0.9, 0.9, (4, 2)), np.zeros(2))
        decision = coordinator.decide(tick)
        if decision.solver.relaxed or decision.solver.status != "optimal":
            continue
        problem = coordinator.build(tick)
        want = reference.solve(problem.rows.G, problem.rows.h, problem.rows.weight, problem.u_ref)
        assert want.status == "optimal"
        np.testing.assert_allclose(decision.u, want.u, atol=1e-7)
        soft_binding = any(b.name in decision.active for b in BEHAVIOURS)
        if decision.solver.backend == "daqp-slack":
            lifted += 1
        elif soft_binding:
            fast += 1
    assert fast >= 5 and lifted >= 50  # both paths were taken
