"""The coordinators against each other and against brute force, on seeded random ticks."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from qpshare.apps.bench import random_tick
from qpshare.control.builder import build_tick
from qpshare.control.chair import ChairParams, J_inv
from qpshare.control.constraints import GoalConstraint, HalfSpaces, ObstacleConstraint
from qpshare.control.coordinators import PaperCoordinator, QPCoordinator
from qpshare.control.solvers import QPResult
from qpshare.control.tick import Mode, Tick
from qpshare.reference import qp2_brute_force

CHAIR = ChairParams()


def _paper_rows(tick: Tick, delta: float = 0.5) -> HalfSpaces:
    parts = [GoalConstraint().rows(tick), ObstacleConstraint(CHAIR, delta).rows(tick)]
    return HalfSpaces.stack([p for p in parts if p is not None])


@pytest.mark.parametrize("kind", ["goal", "obstacle"])
def test_with_one_constraint_qp_and_paper_agree(kind: str) -> None:
    rng = np.random.default_rng(100 if kind == "goal" else 200)
    paper, qp = PaperCoordinator(), QPCoordinator()
    worst = 0.0
    modes = set()
    for _ in range(5000):
        if kind == "goal":
            tick = random_tick(rng, goal=True, n_obstacles=0)
        else:
            tick = random_tick(rng, goal=False, user=bool(rng.random() < 0.8), n_obstacles=1)
        a, b = paper.decide(tick), qp.decide(tick)
        worst = max(worst, float(np.max(np.abs(a.u - b.u))))
        assert a.mode == b.mode
        modes.add(a.mode)
    assert worst <= 1e-9
    expected = (
        {Mode.GOAL_PROJECTED, Mode.GOAL_DROPPED}
        if kind == "goal"
        else {Mode.OBSTACLE_PROJECTED, Mode.STOPPED}
    )
    assert modes >= expected


def test_with_several_constraints_qp_is_the_brute_force_optimum(
    record_property: Callable[[str, object], None],
) -> None:
    rng = np.random.default_rng(300)
    qp, paper = QPCoordinator(stop_rule="none"), PaperCoordinator(gamma_limit=math.pi)
    checked = violated = 0
    for _ in range(3000):
        tick = random_tick(rng, n_obstacles=int(rng.integers(2, 25)))
        rows = _paper_rows(tick)
        if len(rows) < 2:
            continue
        problem = qp.build(tick)
        d = qp.decide(tick)
        assert np.all(rows.residual(d.u) <= 1e-9)
        ref = qp2_brute_force(rows.G, rows.h, problem.u_ref)
        assert ref is not None
        assert np.max(np.abs(d.u - ref)) <= 1e-9
        checked += 1
        violated += int(np.any(rows.residual(paper.decide(tick).u) > 1e-9))
    record_property("paper_outputs_violating_a_row", f"{violated}/{checked}")
    print(f"\npaper outputs that violate a row of the QP: {violated} of {checked}")
    assert checked > 2000


def _tick(**kw: object) -> Tick:
    base: dict[str, object] = {"q": np.zeros(2), "theta": 0.0}
    base.update(kw)
    return Tick(**base)  # type: ignore[arg-type]


def test_edge_cases() -> None:
    paper, qp = PaperCoordinator(), QPCoordinator()
    grad = np.array([-0.8, 0.0])  # u_phi = (0.8, 0)
    for c in (paper, qp):
        # u_h = 0: the user holds the chair still
        d = c.decide(_tick(u_h=np.zeros(2), grad_phi=grad))
        assert np.all(d.u == 0) and d.mode == Mode.MANUAL
        # no goal, no user: idle
        assert c.decide(_tick()).mode == Mode.IDLE
        # input at exactly pi/2 from the plan is consistent: kept
        d = c.decide(_tick(u_h=np.array([0.0, 0.5]), grad_phi=grad))
        np.testing.assert_allclose(d.u, [0.0, 0.5], atol=1e-15)
        # just beyond pi/2 it is projected onto the plan's tangent
        d = c.decide(_tick(u_h=np.array([-0.01, 0.5]), grad_phi=grad))
        np.testing.assert_allclose(d.u, [0.0, 0.5], atol=1e-12)
        assert d.mode == Mode.GOAL_PROJECTED
        # at exactly phi_limit the goal is dropped
        lim = c.phi_limit
        u = 0.5 * np.array([math.cos(lim), math.sin(lim)])
        assert c.decide(_tick(u_h=u, grad_phi=grad)).mode == Mode.GOAL_DROPPED
        # a return exactly at delta is not active; just inside it is
        at = np.array([[CHAIR.radius + c.delta, 0.0]])
        d = c.decide(_tick(u_h=np.array([0.5, 0.1]), obstacles=at))
        assert d.mode == Mode.MANUAL
        d = c.decide(_tick(u_h=np.array([0.5, 0.1]), obstacles=at - [1e-9, 0.0]))
        assert d.mode == Mode.OBSTACLE_PROJECTED
        np.testing.assert_allclose(d.u, [0.0, 0.1], atol=1e-12)
        # straight at it (inside the gamma_limit cone): stop
        d = c.decide(_tick(u_h=np.array([0.5, 0.0]), obstacles=at - [0.1, 0.0]))
        assert d.mode == Mode.STOPPED and np.all(d.u == 0)
        # at exactly gamma_limit from u_g the paper stops too
        g = c.gamma_limit
        u = 0.5 * np.array([-math.cos(g), math.sin(g)])
        assert c.decide(_tick(u_h=u, obstacles=at - [0.1, 0.0])).mode == Mode.STOPPED
        assert np.all(np.isfinite(d.nu))


def test_qp_is_built_without_solving_it() -> None:
    qp = QPCoordinator(speed_limits=True)
    tick = _tick(
        u_h=np.array([0.3, 0.2]),
        grad_phi=np.array([-0.5, 0.1]),
        obstacles=np.array([[0.6, 0.0], [0.0, 0.7]]),
    )
    problem = qp.build(tick)
    assert problem.rows.labels.count("goal") == 1
    assert problem.rows.labels.count("obstacle") == 2
    assert (
        problem.rows.labels.count("speed") == 4 and problem.rows.labels.count("acceleration") == 4
    )
    np.testing.assert_allclose(problem.u_ref, [0.3, 0.2])


class _Garbage:
    name = "garbage"

    def __init__(self, mode: str) -> None:
        self.mode = mode

    def solve(self, G: np.ndarray, h: np.ndarray, r: np.ndarray) -> QPResult:
        if self.mode == "raise":
            raise RuntimeError("solver crashed")
        if self.mode == "nan":
            return QPResult(np.array([np.nan, 1.0]), "optimal")
        return QPResult(r + 10.0 * G[0], "optimal")  # claims success, violates row 0


@pytest.mark.parametrize("mode", ["raise", "nan", "violating"])
def test_a_failing_backend_falls_back_to_the_exact_solver(mode: str) -> None:
    rng = np.random.default_rng(7)
    bad, good = QPCoordinator(backend=_Garbage(mode)), QPCoordinator()
    for _ in range(200):
        tick = random_tick(rng, n_obstacles=int(rng.integers(1, 10)))
        d, ref = bad.decide(tick), good.decide(tick)
        assert np.all(np.isfinite(d.u)) and np.all(np.isfinite(d.nu))
        np.testing.assert_allclose(d.u, ref.u, atol=1e-12)
        if d.solver.backend == "exact" and ref.n_rows and d.solver.status == "optimal":
            assert d.solver.fallback.startswith("exact (")


def test_bad_input_has_a_defined_reaction() -> None:
    kw: dict[str, Any] = {"q": (0.0, 0.0), "theta": 0.3, "chair": CHAIR}
    t = build_tick(**kw, stick=(math.nan, 0.2), gradient=(1.0, 0.0))
    assert t.u_h is None and "stick_invalid" in t.flags
    t = build_tick(**kw, stick=(3.0, -0.5))
    assert "stick_clipped" in t.flags
    np.testing.assert_allclose(np.hypot(*t.u_h), CHAIR.v_max * math.hypot(1.0, 0.5))  # type: ignore[misc]
    t = build_tick(**kw, gradient=(math.inf, 0.0))
    assert t.grad_phi is None and "gradient_invalid" in t.flags
    t = build_tick(**kw, gradient=(0.0, 0.0))
    assert t.grad_phi is None and "at_goal" in t.flags
    t = build_tick(**kw, returns=[[1.0, 0.0], [math.nan, 0.0], [math.inf, 1.0]])
    assert len(t.obstacles) == 1 and "returns_dropped" in t.flags
    t = build_tick(**kw, stick=(1.0, 0.0), returns=[[0.1, 0.0]])
    assert "return_inside" in t.flags
    for c in (PaperCoordinator(), QPCoordinator()):
        d = c.decide(t)
        assert d.mode == Mode.STOPPED and np.all(d.u == 0) and "return_inside" in d.flags
    for contact in (0.5, math.nan):  # a body on its way (or a tracker that cannot tell)
        t = build_tick(**kw, stick=(1.0, 0.0), gradient=(1.0, 0.0), contact_time=contact)
        assert "body_closing" in t.flags and not t.faults
        for c in (PaperCoordinator(), QPCoordinator()):
            d = c.decide(t)
            assert d.mode == Mode.STOPPED and np.all(d.u == 0) and "body_closing" in d.flags
    t = build_tick(**kw, stick=(1.0, 0.0), contact_time=math.inf)
    assert "body_closing" not in t.flags and QPCoordinator().decide(t).mode != Mode.STOPPED


def test_infeasible_rows_give_way_in_order_and_the_chair_stops_last() -> None:
    # moving fast toward an obstacle: the deceleration limit cannot meet the obstacle row
    qp = QPCoordinator(speed_limits=True, stop_rule="none")
    tick = _tick(
        u_h=np.array([0.8, 0.0]),
        obstacles=np.array([[CHAIR.radius + 0.2, 0.0]]),
        nu_prev=np.array([0.8, 0.0]),
        dt=0.05,
    )
    d = qp.decide(tick)
    assert d.solver.relaxed == ("acceleration",)
    assert d.u[0] <= 1e-12
    # barrier rows that cannot all be met (surrounded, inside c_min): stop
    ring = (CHAIR.radius + 0.05) * np.array(
        [[math.cos(a), math.sin(a)] for a in np.linspace(0, 2 * math.pi, 12, endpoint=False)]
    )
    qp = QPCoordinator(barrier_gain=2.0, c_min=0.1, stop_rule="none")
    d = qp.decide(_tick(u_h=np.array([0.3, 0.0]), obstacles=ring))
    assert d.mode == Mode.STOPPED and d.solver.fallback == "stop"


def test_speed_limits_as_rows_keep_nu_within_the_chair_limits() -> None:
    rng = np.random.default_rng(11)
    qp = QPCoordinator(speed_limits=True, stop_rule="none")
    for _ in range(500):
        tick = random_tick(rng, user=True)
        d = qp.decide(tick)
        if "acceleration" in d.solver.relaxed or d.mode == Mode.STOPPED:
            continue
        nu = J_inv(tick.theta, CHAIR.d) @ d.u
        assert abs(nu[0]) <= CHAIR.v_max + 1e-9 and abs(nu[1]) <= CHAIR.omega_max + 1e-9
        assert abs(nu[0] - tick.nu_prev[0]) <= CHAIR.a_max * tick.dt + 1e-9
