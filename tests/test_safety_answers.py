"""Issue 11, item 4: every answer is checked for what it claims, and the check cannot be fooled."""

from __future__ import annotations

import math
import time
from types import SimpleNamespace

import numpy as np
import pytest

from qpshare.apps.bench import random_tick
from qpshare.control import _qp2, guard
from qpshare.control.coordinators import QPCoordinator
from qpshare.control.solvers import QPResult, certify, check_answer, make_backend
from qpshare.control.tick import Decision, Tick
from qpshare.reference import qp2_brute_force

EXACT = make_backend("exact")


class Faulty:
    """A backend that answers like the exact solver, but for one kind of fault."""

    name = "faulty"

    def __init__(self, fault: str, delay: float = 0.03, clock: list[float] | None = None) -> None:
        self.fault = fault
        self.delay = delay
        self.clock = clock
        self.calls = 0

    def solve(self, G: np.ndarray, h: np.ndarray, r: np.ndarray) -> QPResult:
        self.calls += 1
        good = EXACT.solve(G, h, r)
        if self.fault == "nan":
            return QPResult(np.array([math.nan, good.u[1]]), "optimal")
        if self.fault == "infeasible point":
            return QPResult(r + 10.0 * G[0], "optimal")
        if self.fault == "suboptimal point":
            # feasible (0 is, for these rows) but not the optimum: what ProxQP gives at its defaults
            return QPResult(0.5 * good.u, "optimal")
        if self.fault == "raises":
            raise RuntimeError("solver crashed")
        if self.fault == "returns None":
            return None  # type: ignore[return-value]
        if self.fault == "wrong shape":
            return QPResult(np.zeros(3), "optimal")
        if self.fault == "mutates its inputs":
            # loosen the rows it was handed so that its own answer looks feasible
            h[:] = 1e9
            G[:] = 0.0
            return QPResult(r.copy(), "optimal")
        if self.fault == "claims infeasible":
            return QPResult(np.zeros(2), "infeasible")
        if self.fault == "too slow":
            if self.clock is None:
                time.sleep(self.delay)
            else:
                self.clock[0] += self.delay
            return good
        raise AssertionError(self.fault)


REPORTED = {
    "nan": "non-finite",
    "infeasible point": "violates a row",
    "suboptimal point": "not optimal",
    "raises": "RuntimeError: solver crashed",
    "returns None": "returned NoneType",
    "wrong shape": "non-finite answer",
    "mutates its inputs": "mutated its inputs",
    "claims infeasible": "infeasible",
    "too slow": "over budget",
}


def _ticks(n: int, seed: int) -> list[Tick]:
    rng = np.random.default_rng(seed)
    return [random_tick(rng, n_obstacles=int(rng.integers(1, 12))) for _ in range(n)]


def _hard_ok(qp: QPCoordinator, tick: Tick, d: Decision) -> bool:
    rows = qp.build(tick).rows
    if not len(rows):
        return True
    keep = ~np.isin(np.asarray(rows.labels), d.solver.relaxed)
    return not check_answer(d.u, rows.G[keep], rows.h[keep])


@pytest.mark.parametrize("fault", list(REPORTED))
def test_each_backend_fault_gives_the_exact_answer_and_is_reported(fault: str) -> None:
    ticks = _ticks(40 if fault == "too slow" else 150, 7)
    slow = fault == "too slow"
    bad = QPCoordinator(
        stop_rule="none",
        backend=Faulty(fault, delay=0.003),
        time_budget=0.002 if slow else None,
        max_overruns=10**6,  # benching is tested below
    )
    good = QPCoordinator(stop_rule="none")
    solved = 0
    for tick in ticks:
        d, ref = bad.decide(tick), good.decide(tick)
        assert np.all(np.isfinite(d.u)) and np.all(np.isfinite(d.nu))
        np.testing.assert_allclose(d.u, ref.u, atol=1e-12)
        assert d.mode == ref.mode and _hard_ok(good, tick, d)
        if ref.solver.backend == "exact":  # the backend was asked
            solved += 1
            if fault == "suboptimal point" and np.hypot(*ref.u) < 1e-6:
                continue  # half of 0 is the optimum
            assert d.solver.backend == "exact", d.solver
            assert d.solver.fallback.startswith("exact (") and REPORTED[fault] in d.solver.fallback
    assert solved > 10


def test_a_backend_that_keeps_overrunning_is_benched_for_the_episode() -> None:
    slow = Faulty("too slow", delay=0.004)
    qp = QPCoordinator(stop_rule="none", backend=slow, time_budget=0.002, max_overruns=3)
    ticks = [
        t
        for t in _ticks(60, 8)
        if QPCoordinator(stop_rule="none").decide(t).solver.backend == "exact"
    ]
    fallbacks = [qp.decide(t).solver.fallback for t in ticks[:6]]
    assert all("over budget" in f for f in fallbacks[:3])
    assert all("benched" in f for f in fallbacks[3:]) and qp.benched
    calls = slow.calls
    qp.decide(ticks[6])
    assert slow.calls == calls  # benched: not asked at all
    qp.reset()
    assert not qp.benched
    assert "over budget" in qp.decide(ticks[7]).solver.fallback and slow.calls == calls + 1
    # a fast answer in between resets the count: one overrun now and then is not benched
    flaky = QPCoordinator(stop_rule="none", backend=Faulty("too slow", 0.02), time_budget=0.01)
    fast = Faulty("nan")
    for i, t in enumerate(ticks[:12]):
        flaky._guard.backend = flaky.backend if i % 2 == 0 else fast  # type: ignore[assignment]
        flaky.decide(t)
    assert not flaky.benched


def test_the_budget_holds_for_a_whole_decision(monkeypatch: pytest.MonkeyPatch) -> None:
    """A decision that asks the backend twice (relaxing a row) counts both calls.

    The guard's clock is a fake that only the backend advances (30 ms a call, against a 45 ms
    budget), so the test does not depend on how loaded the machine is.
    """
    now = [0.0]
    monkeypatch.setattr(guard, "time", SimpleNamespace(perf_counter=lambda: now[0]))
    slow = Faulty("too slow", delay=0.03, clock=now)
    qp = QPCoordinator(stop_rule="none", speed_limits=True, backend=slow, time_budget=0.045)
    chair = qp.chair
    tick = Tick(
        np.zeros(2),
        0.0,
        u_h=np.array([0.8, 0.0]),
        obstacles=np.array([[chair.radius + 0.2, 0.0]]),
        nu_prev=np.array([0.8, 0.0]),
    )
    QPCoordinator(stop_rule="none", speed_limits=True).decide(tick)  # compiled code loaded
    d = qp.decide(tick)
    assert d.solver.relaxed == ("acceleration",)
    assert "over budget" in d.solver.fallback
    assert slow.calls == 2  # the third problem of this decision went to the exact solver


def test_the_certificate_tells_optimal_from_feasible() -> None:
    G = np.array([[1.0, 0.0], [0.0, 1.0]])
    h = np.array([0.0, 0.0])
    r = np.array([1.0, 1.0])
    assert certify(np.zeros(2), G, h, r) == ""
    assert "not optimal" in certify(np.array([-0.1, 0.0]), G, h, r)  # feasible, not optimal
    assert "not optimal" in certify(np.array([0.0, -0.5]), G, h, r)
    assert "violates" in certify(np.array([0.1, 0.0]), G, h, r)
    assert "non-finite" in certify(np.array([math.nan, 0.0]), G, h, r)
    assert certify(np.array([0.0, 0.0]), G, np.array([0.0, math.nan]), r) != ""
    assert certify(np.zeros(2), G, h, np.array([math.nan, 0.0])) != ""
    # many rows binding at one point (a ring of returns): the two nearest in angle suffice
    a = np.linspace(0.0, 2.0 * math.pi, 40, endpoint=False)
    ring = np.stack([np.cos(a), np.sin(a)], axis=1)
    for ref in ([0.3, -0.2], [-1.0, 0.0], [0.0, 2.0]):
        assert certify(np.zeros(2), ring, np.zeros(40), np.array(ref)) == ""
    # a half-plane of rows: r behind them is its own answer, r in front is projected
    half = ring[np.cos(a) > 0.01]
    assert certify(np.zeros(2), half, np.zeros(len(half)), np.array([1.0, 0.0])) == ""
    assert "not optimal" in certify(np.zeros(2), half, np.zeros(len(half)), np.array([-1.0, 0.0]))


def test_the_exact_solver_is_always_certified_and_nan_is_never_feasible() -> None:
    rng = np.random.default_rng(21)
    for _ in range(2000):
        m = int(rng.integers(1, 25))
        G = rng.normal(size=(m, 2))
        h = rng.normal(size=m) * rng.choice([0.0, 1.0])
        r = rng.normal(size=2) * 2
        res = EXACT.solve(G, h, r)
        if qp2_brute_force(G, h, r) is not None:
            assert res.status == "optimal" and certify(res.u, G, h, r) == ""
        G[rng.integers(m)] = math.nan
        assert EXACT.solve(G, h, r).status != "optimal"
    G = np.array([[1.0, 0.0]])
    assert EXACT.solve(G, np.array([math.nan]), np.array([1.0, 0.0])).status != "optimal"
    assert EXACT.solve(G, np.array([0.0]), np.array([math.nan, 0.0])).status != "optimal"
    assert not _qp2._feasible(G, np.array([math.nan]), 0.0, 0.0)


def test_no_zero_division_from_a_denormal_row() -> None:
    """The fuzzer's crash: the squared length of a tiny row underflows to 0 in the projection."""
    G = np.array([[1e-170, 0.0], [0.0, 1.0]])
    h = np.array([-1e-171, -1.0])
    u, status, _, _ = _qp2.solve(G, h, np.zeros(2))
    assert status == _qp2.OPTIMAL and np.all(np.isfinite(u))
    for row in ([5e-324, 0.0], [1e-200, -1e-200], [0.0, 0.0]):
        G = np.array([row, [0.0, 1.0], [1.0, 1.0]])
        res = EXACT.solve(G, np.array([-1e-190, -1.0, -0.5]), np.array([1.0, 1.0]))
        assert np.all(np.isfinite(res.u))
    # through the coordinator, with the exact solver as the fallback of a failing backend
    qp = QPCoordinator(stop_rule="none", backend=Faulty("raises"))
    tick = Tick(np.zeros(2), 0.0, u_h=np.array([0.5, 0.5]), grad_phi=np.array([1e-300, 0.0]))
    d = qp.decide(tick)
    assert np.all(np.isfinite(d.u))


def test_nothing_not_finite_or_outside_the_rows_is_optimal() -> None:
    """Ticks made by hand with non-finite rows: the coordinator stops instead of answering."""
    for backend in ("exact", Faulty("nan"), Faulty("infeasible point")):
        qp = QPCoordinator(stop_rule="none", backend=backend)
        tick = Tick(
            np.zeros(2),
            0.0,
            u_h=np.array([0.5, 0.0]),
            obstacles=np.array([[0.6, 0.0], [0.0, 0.6]]),
            grad_phi=np.array([math.nan, 1.0]),
        )
        d = qp.decide(tick)
        assert np.all(np.isfinite(d.u))
        if d.solver.status == "optimal":
            assert _hard_ok(QPCoordinator(stop_rule="none"), tick, d) or not np.any(d.u)
        else:
            assert not np.any(d.u)
