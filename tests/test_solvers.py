"""Every installed backend against the exact solver and the brute-force optimum."""

from __future__ import annotations

import numpy as np
import pytest

from qpshare import SolverError
from qpshare.apps.bench import random_tick
from qpshare.control.coordinators import QPCoordinator
from qpshare.control.solvers import available_backends, check_answer, make_backend
from qpshare.reference import qp2_brute_force

# Backends that claim an exact answer; the others (qpsolvers' OSQP and ProxQP at their default
# tolerances) are only required to be made safe by the coordinator's check and fallback.
EXACT = {"exact", "daqp", "osqp", "casadi-qpoases", "qpsolvers-daqp", "qpsolvers-quadprog"}


def _corpus(n: int, seed: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    out: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    coordinators = [
        QPCoordinator(stop_rule="none"),
        QPCoordinator(barrier_gain=1.5, stop_rule="none"),
        QPCoordinator(speed_limits=True, stop_rule="none"),
    ]
    while len(out) < n:
        tick = random_tick(rng, n_obstacles=int(rng.integers(1, 30)))
        problem = coordinators[len(out) % 3].build(tick)
        rows = problem.rows
        binding = len(rows) and check_answer(problem.u_ref, rows.G, rows.h, tol=0.0)
        if binding and qp2_brute_force(rows.G, rows.h, problem.u_ref) is not None:
            out.append((rows.G, rows.h, problem.u_ref))
    return out


CORPUS = _corpus(300, 5)


def test_the_exact_solver_is_the_brute_force_optimum() -> None:
    exact = make_backend("exact")
    rng = np.random.default_rng(9)
    for _ in range(3000):
        m = int(rng.integers(1, 30))
        G = rng.normal(size=(m, 2))
        h = rng.normal(size=m) * rng.choice([0.0, 1.0])
        r = rng.normal(size=2) * 2
        res = exact.solve(G, h, r)
        ref = qp2_brute_force(G, h, r)
        if ref is None:
            assert res.status == "infeasible"
        else:
            assert res.status == "optimal"
            assert np.max(np.abs(res.u - ref)) <= 1e-9


@pytest.mark.parametrize("name", available_backends())
def test_every_installed_backend_agrees_with_the_exact_solver(name: str) -> None:
    backend, exact = make_backend(name), make_backend("exact")
    worst = 0.0
    failures = 0
    for G, h, r in CORPUS:
        res = backend.solve(G, h, r)
        if res.status != "optimal":
            failures += 1
            continue
        worst = max(worst, float(np.max(np.abs(res.u - exact.solve(G, h, r).u))))
    if name in EXACT:
        assert failures == 0
        assert worst <= 1e-9, f"{name} is off by {worst:.3g}"
    # through the coordinator, any backend's command satisfies every row
    qp = QPCoordinator(backend=name, stop_rule="none")
    rng = np.random.default_rng(3)
    for _ in range(60):
        tick = random_tick(rng, n_obstacles=int(rng.integers(1, 20)))
        d = qp.decide(tick)
        rows = qp.build(tick).rows
        assert not check_answer(d.u, rows.G, rows.h)


def test_unknown_backends_are_reported() -> None:
    with pytest.raises(SolverError, match="unknown backend"):
        make_backend("magic")
    with pytest.raises(SolverError, match="not installed"):
        make_backend("qpsolvers-nonexistent")
    assert "exact" in available_backends()
