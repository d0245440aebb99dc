"""The QP coordinator's compiled rows, solve and classification against numpy references."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qpshare.apps.bench import random_tick
from qpshare.apps.bench.control import TICK_PARTS, bench_tick, tick_report
from qpshare.apps.bench.solvers import bench_coordinators, coordinators_report
from qpshare.control.chair import ChairParams, J_inv
from qpshare.control.coordinators import QPCoordinator
from qpshare.control.tick import Mode, Tick
from qpshare.reference import qp2_brute_force, qp_tick_rows

CHAIR = ChairParams()
CONFIGS = {
    "paper rows": {},
    "barrier + limits": {"stop_rule": "none", "barrier_gain": 1.5, "speed_limits": True},
    "barrier, no sweep": {"barrier_gain": 1.5, "c_min": 0.01},
}


def _ticks(seed: int, n: int) -> list[Tick]:
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        t = random_tick(rng)
        dt = float(rng.choice([0.05, 0.2]))  # a recording's ticks may be longer than the sweep
        if i % 4 == 0:  # some unseen sectors too
            a = rng.uniform(-math.pi, math.pi, int(rng.integers(1, 4)))
            unknown = np.stack([np.cos(a), np.sin(a)], axis=1)
            t = Tick(t.q, t.theta, t.u_h, t.grad_phi, t.obstacles, t.nu_prev, unknown=unknown)
        out.append(
            Tick(t.q, t.theta, t.u_h, t.grad_phi, t.obstacles, t.nu_prev, dt, unknown=t.unknown)
        )
    return out


@pytest.mark.parametrize("config", CONFIGS)
def test_rows_are_the_numpy_rows(config: str) -> None:
    qp = QPCoordinator(**CONFIGS[config])  # type: ignore[arg-type]
    c = qp.chair
    for tick in _ticks(10, 600):
        rows = qp.build(tick).rows
        G, h, labels = qp_tick_rows(
            tick.q,
            tick.theta,
            tick.grad_phi,
            tick.u_h,
            tick.obstacles,
            tick.unknown,
            tick.nu_prev,
            tick.dt,
            (c.radius, c.d, c.v_max, c.omega_max, c.a_max, c.alpha_max),
            qp.delta,
            qp.barrier_gain,
            qp.c_min,
            _turn(qp),
            qp.phi_limit,
            qp.speed_limits,
        )
        assert rows.labels == labels
        np.testing.assert_allclose(rows.G, G, rtol=0.0, atol=1e-15)
        np.testing.assert_allclose(rows.h, h, rtol=0.0, atol=1e-15)


def _turn(qp: QPCoordinator) -> float:
    """φ of the QP's swept rows: ω_max over the default sweep of 0.1 s, 0 for the paper's rows."""
    return 0.0 if qp.barrier_gain <= 0.0 else qp.chair.omega_max * 0.1


@pytest.mark.parametrize("config", CONFIGS)
def test_decisions_are_optimal_classified_and_nu_is_numpys(config: str) -> None:
    qp = QPCoordinator(**CONFIGS[config])  # type: ignore[arg-type]
    seen = set()
    for tick in _ticks(11, 1500):
        d = qp.decide(tick)
        seen.add(d.mode)
        # ν bit for bit as numpy computes J(θ)⁻¹ u: the seeded logs depend on it
        assert np.array_equal(d.nu, J_inv(tick.theta, qp.chair.d) @ d.u)
        if d.solver.status != "optimal":
            assert not np.any(d.u) and d.mode == Mode.STOPPED
            continue
        rows = qp.build(tick).rows
        keep = ~np.isin(np.asarray(rows.labels), d.solver.relaxed)
        G, h = rows.G[keep], rows.h[keep]
        r = qp.build(tick).u_ref
        best = qp2_brute_force(G, h, r)
        assert best is not None
        np.testing.assert_allclose(d.u, best, atol=1e-7)
        binding = G @ d.u - h > -1e-9 * (1.0 + np.abs(h))
        labels = np.asarray(rows.labels)[keep]
        assert d.active == tuple(sorted(set(labels[binding])))
        if np.hypot(*(d.u - r)) <= 1e-9:
            assert d.mode in (Mode.IDLE, Mode.AUTONOMOUS, Mode.MANUAL, Mode.GOAL_DROPPED)
        elif not np.any(d.u):
            assert d.mode == Mode.STOPPED
        elif {"obstacle", "unknown"} & set(d.active):
            assert d.mode == Mode.OBSTACLE_PROJECTED
        elif "goal" in d.active:
            assert d.mode == Mode.GOAL_PROJECTED
    assert Mode.OBSTACLE_PROJECTED in seen and len(seen) >= 4


def test_relaxation_drops_acceleration_then_goal() -> None:
    qp = QPCoordinator(stop_rule="none", speed_limits=True)
    # moving fast toward a wall 5 cm away: the acceleration band cannot stop it in one tick
    tick = Tick(
        np.zeros(2),
        0.0,
        u_h=np.array([0.8, 0.0]),
        obstacles=np.array([[CHAIR.radius + 0.05, 0.0]]),
        nu_prev=np.array([0.8, 0.0]),
    )
    d = qp.decide(tick)
    assert d.solver.relaxed == ("acceleration",) and d.solver.status == "optimal"
    assert d.u[0] <= 1e-12 and "acceleration" not in d.active


def test_bench_reports_the_decision_beside_the_bare_solve() -> None:
    figures = bench_coordinators(n=60)
    for name in ("qp (exact)", "qp barrier + limits"):
        assert figures[name] > 0.0 and figures[f"{name}: qpsolvers-daqp, same rows"] > 0.0
        assert figures[f"{name}: decision / solve"] > 0.0
    assert "decision / solve" in coordinators_report(figures)


def test_bench_tick_times_every_part_over_the_episodes() -> None:
    figures = bench_tick("paper_room", runs=1)
    for part in (*TICK_PARTS, "whole tick", "control tick", "simulator step"):
        assert 0.0 < figures[f"{part} p50"] <= figures[f"{part} p99"]
    parts = sum(figures[f"{part} p50"] for part in TICK_PARTS)
    assert figures["sum of parts p50"] == parts
    assert figures["ticks"] > 100
    assert "sum of parts" in tick_report(figures, "paper_room")
