"""QP backends by name for ``min ½‖u − r‖² s.t. G u <= h`` (2 variables, 1 to ~400 rows).

=====================  ========================================================================
name                   what it is
=====================  ========================================================================
``exact``              the compiled closed-form 2-D solver of :mod:`qpshare.control._qp2`
``daqp``               DAQP called directly (dual active set)
``osqp``               OSQP called directly, one persistent warm-started workspace, tight
                       tolerances (1e-11), rho = 1
``casadi-qpoases``     CasADi's ``conic`` interface to qpOASES, one solver per row count
``qpsolvers-NAME``     every solver qpsolvers finds installed (osqp, daqp, quadprog, proxqp, ...),
                       at its default settings
=====================  ========================================================================

A backend only solves; the coordinator checks every answer itself, on its own copy of the
problem, for what the answer claims (:func:`certify`: finite, within every row, and optimal by the
KKT conditions of the 2-D problem), within a time budget, and falls back to ``exact`` (whose
answer is checked the same way), then to stopping.
"""

from __future__ import annotations

import contextlib
import os
import sys
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray
from scipy import sparse

from qpshare.control import _qp2
from qpshare.control.certificate import ANSWER_TOLERANCE, KKT_TOLERANCE, certify, check_answer
from qpshare.errors import SolverError

__all__ = [
    "ANSWER_TOLERANCE",
    "DEFAULT_BACKEND",
    "KKT_TOLERANCE",
    "Backend",
    "QPResult",
    "SlackQP",
    "SlackResult",
    "available_backends",
    "certify",
    "check_answer",
    "make_backend",
]

DEFAULT_BACKEND = "exact"


@dataclass(frozen=True)
class QPResult:
    """A backend's answer.

    Attributes:
        u: The solution (2,); meaningless unless status is "optimal".
        status: "optimal", "infeasible", or the backend's own word for a failure.
    """

    u: NDArray[np.float64]
    status: str


class Backend(Protocol):
    """Solves ``min ½‖u − r‖² s.t. G u <= h``."""

    name: str

    def solve(
        self, G: NDArray[np.float64], h: NDArray[np.float64], r: NDArray[np.float64]
    ) -> QPResult:
        """Solve one problem."""
        ...


class ExactBackend:
    """The compiled closed-form 2-D solver; exact to rounding."""

    name = "exact"

    def solve(
        self, G: NDArray[np.float64], h: NDArray[np.float64], r: NDArray[np.float64]
    ) -> QPResult:
        """Solve one problem."""
        u, status, _, _ = _qp2.solve(
            np.ascontiguousarray(G, dtype=float),
            np.ascontiguousarray(h, dtype=float),
            np.ascontiguousarray(r, dtype=float),
        )
        word = {_qp2.OPTIMAL: "optimal", _qp2.INFEASIBLE: "infeasible"}.get(status, "numerical")
        return QPResult(u, word)


class DAQPBackend:
    """DAQP called directly, with a primal tolerance of 1e-12.

    Its default of 1e-6 leaves answers off by 1e-7 on problems with many nearly parallel rows.
    """

    name = "daqp"

    def __init__(self) -> None:
        import daqp

        self._daqp = daqp
        self._H = np.eye(2)

    def solve(
        self, G: NDArray[np.float64], h: NDArray[np.float64], r: NDArray[np.float64]
    ) -> QPResult:
        """Solve one problem."""
        m = len(h)
        x, _, flag, _ = self._daqp.solve(
            self._H,
            -np.asarray(r, dtype=float),
            np.ascontiguousarray(G, dtype=float),
            np.ascontiguousarray(h, dtype=float),
            np.full(m, -1e30),
            np.zeros(m, dtype=np.intc),
            primal_tol=1e-12,
        )
        status = (
            "optimal" if flag in (1, 2) else ("infeasible" if flag == -1 else f"daqp flag {flag}")
        )
        return QPResult(np.asarray(x, dtype=float), status)


class OSQPBackend:
    """OSQP with one persistent workspace, warm-started from the previous answer.

    Settings: tolerances of 1e-11 and rho = 1 (P is the identity and the rows have unit length,
    so no rescaling is needed; the default rho = 0.1 left one problem in 300 unconverged after
    200,000 iterations on the test corpus).  Solution polishing is off: it is not needed at these
    tolerances, and OSQP 1.x prints a line to standard output for every problem it finds
    nothing to polish in, whatever ``verbose`` says.
    """

    name = "osqp"
    settings: dict[str, Any] = {  # noqa: RUF012
        "rho": 1.0,
        "eps_abs": 1e-11,
        "eps_rel": 1e-11,
        "max_iter": 200000,
        "polishing": False,
        "warm_starting": True,
        "verbose": False,
    }

    def __init__(self) -> None:
        import osqp

        self._osqp = osqp
        self._solver: Any = None
        self._cap = 0

    def _setup(self, cap: int) -> None:
        self._cap = cap
        rows = np.tile(np.arange(cap), 2)
        indptr = np.array([0, cap, 2 * cap])
        A = sparse.csc_matrix((np.ones(2 * cap), rows, indptr), shape=(cap, 2))
        P = sparse.csc_matrix(np.triu(np.eye(2)))
        self._solver = self._osqp.OSQP()
        self._solver.setup(
            P, np.zeros(2), A, np.full(cap, -np.inf), np.full(cap, np.inf), **self.settings
        )

    def solve(
        self, G: NDArray[np.float64], h: NDArray[np.float64], r: NDArray[np.float64]
    ) -> QPResult:
        """Solve one problem."""
        m = len(h)
        if m > self._cap or self._solver is None:
            self._setup(max(8, 1 << max(0, m - 1).bit_length()))
        cap = self._cap
        Ax = np.zeros(2 * cap)
        Ax[:m] = G[:, 0]
        Ax[cap : cap + m] = G[:, 1]
        upper = np.full(cap, np.inf)
        upper[:m] = h
        self._solver.update(q=-np.asarray(r, dtype=float), u=upper, Ax=Ax)
        res = self._solver.solve(raise_error=False)
        word = str(res.info.status).lower()
        if "solved" in word and "inaccurate" not in word:
            return QPResult(np.asarray(res.x, dtype=float), "optimal")
        if "infeasible" in word:
            return QPResult(np.zeros(2), "infeasible")
        return QPResult(np.asarray(res.x, dtype=float), word)


class CasadiBackend:
    """CasADi ``conic`` with qpOASES, one compiled solver per row count."""

    name = "casadi-qpoases"

    def __init__(self) -> None:
        import casadi

        self._ca = casadi
        self._solvers: dict[int, Any] = {}

    def _solver(self, m: int) -> Any:
        if m not in self._solvers:
            ca = self._ca
            spec = {"h": ca.Sparsity.dense(2, 2), "a": ca.Sparsity.dense(m, 2)}
            opts = {"printLevel": "none", "error_on_fail": False, "verbose": False}
            with _quiet_stdout():  # qpOASES prints its licence banner on creation
                self._solvers[m] = ca.conic(f"qp{m}", "qpoases", spec, opts)
        return self._solvers[m]

    def solve(
        self, G: NDArray[np.float64], h: NDArray[np.float64], r: NDArray[np.float64]
    ) -> QPResult:
        """Solve one problem."""
        m = len(h)
        solver = self._solver(m)
        out = solver(
            h=np.eye(2), g=-np.asarray(r, dtype=float), a=G, lba=np.full(m, -np.inf), uba=h
        )
        stats = solver.stats()
        x = np.asarray(out["x"], dtype=float).reshape(2)
        if stats.get("success", False):
            return QPResult(x, "optimal")
        word = str(stats.get("return_status", "failed")).lower()
        return QPResult(x, "infeasible" if "infeas" in word else word)


class QpsolversBackend:
    """A solver through ``qpsolvers.solve_problem`` at its default settings."""

    def __init__(self, solver: str) -> None:
        import qpsolvers

        if solver not in qpsolvers.available_solvers:
            raise SolverError(f"qpsolvers solver '{solver}' is not installed")
        self._qp = qpsolvers
        self._solver = solver
        self.name = f"qpsolvers-{solver}"
        self._P = sparse.csc_matrix(np.eye(2)) if solver == "osqp" else np.eye(2)

    def solve(
        self, G: NDArray[np.float64], h: NDArray[np.float64], r: NDArray[np.float64]
    ) -> QPResult:
        """Solve one problem."""
        Gm = sparse.csc_matrix(G) if self._solver == "osqp" else G
        problem = self._qp.Problem(self._P, -np.asarray(r, dtype=float), Gm, h)
        with warnings.catch_warnings():
            # qpsolvers' own warnings about its solvers (status words, deprecations): the
            # status is read from the solution and reported by the coordinator instead.
            warnings.simplefilter("ignore")
            sol = self._qp.solve_problem(problem, solver=self._solver, verbose=False)
        if sol.found and sol.x is not None:
            return QPResult(np.asarray(sol.x, dtype=float), "optimal")
        return QPResult(np.zeros(2), "not found")


@dataclass(frozen=True)
class SlackResult:
    """The answer of a problem with soft rows.

    Attributes:
        u: The solution (2,); meaningless unless status is "optimal".
        slack: Slack of every row (m,), 0 for the hard rows.
        status: "optimal", "infeasible" (the hard rows alone have no solution), or DAQP's flag.
    """

    u: NDArray[np.float64]
    slack: NDArray[np.float64]
    status: str


class SlackQP:
    """Rows that give way: ``min ½‖u − r‖² + Σ (w_k s_k + ½ ρ s_k²)`` over u and s >= 0.

    Subject to the hard rows ``G_i u <= h_i`` (weight ``inf``) and the soft rows
    ``G_k u <= h_k + s_k``.  The linear term makes the penalty exact: while the soft rows can
    be met and their multipliers stay below w_k, every slack is 0 and the answer is that of the
    problem with all rows hard; ρ keeps the Hessian positive definite.  Solved by DAQP (an
    exact dual active-set method) with the slacks as extra variables.

    Args:
        rho: ρ, the quadratic part of the penalty.
    """

    name = "daqp-slack"

    def __init__(self, rho: float = 1.0) -> None:
        import daqp

        self._daqp = daqp
        self.rho = float(rho)

    def solve(
        self,
        G: NDArray[np.float64],
        h: NDArray[np.float64],
        weight: NDArray[np.float64],
        r: NDArray[np.float64],
    ) -> SlackResult:
        """Solve one problem.

        Args:
            G: Rows (m, 2).
            h: Bounds (m,).
            weight: Slack weight per row (m,), ``inf`` for a hard row.
            r: The reference (2,).

        Returns:
            The answer.
        """
        m = len(h)
        soft = np.flatnonzero(np.isfinite(weight))
        k = len(soft)
        n = 2 + k
        H = np.diag(np.concatenate([np.ones(2), np.full(k, self.rho)]))
        f = np.concatenate([-np.asarray(r, dtype=float), weight[soft]])
        A = np.zeros((m, n))
        A[:, :2] = G
        A[soft, 2 + np.arange(k)] = -1.0
        big = 1e30
        upper = np.concatenate([np.full(n, big), h])
        lower = np.concatenate([np.full(2, -big), np.zeros(k), np.full(m, -big)])
        x, _, flag, _ = self._daqp.solve(
            H,
            f,
            np.ascontiguousarray(A),
            upper,
            lower,
            np.zeros(n + m, dtype=np.intc),
            primal_tol=1e-12,
        )
        x = np.asarray(x, dtype=float)
        slack = np.zeros(m)
        if flag in (1, 2):
            slack[soft] = np.maximum(x[2:], 0.0)
            return SlackResult(x[:2].copy(), slack, "optimal")
        return SlackResult(np.zeros(2), slack, "infeasible" if flag == -1 else f"daqp flag {flag}")


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence writes to file descriptor 1 (C libraries print there, not to sys.stdout)."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def _qpsolvers_names() -> list[str]:
    try:
        import qpsolvers
    except ImportError:
        return []
    return [f"qpsolvers-{s}" for s in sorted(qpsolvers.available_solvers)]


_FACTORIES: dict[str, Callable[[], Backend]] = {
    "exact": ExactBackend,
    "daqp": DAQPBackend,
    "osqp": OSQPBackend,
    "casadi-qpoases": CasadiBackend,
}


def available_backends() -> list[str]:
    """Names of every backend that can be made on this machine."""
    names = []
    for name, factory in _FACTORIES.items():
        try:
            factory()
        except ImportError:
            continue
        names.append(name)
    return names + _qpsolvers_names()


def make_backend(name: str) -> Backend:
    """A fresh backend by name.

    Args:
        name: One of :func:`available_backends`.

    Returns:
        The backend (with its own workspace).

    Raises:
        SolverError: The name is unknown or its library is not installed.
    """
    if name.startswith("qpsolvers-"):
        try:
            return QpsolversBackend(name.removeprefix("qpsolvers-"))
        except ImportError as exc:
            raise SolverError(f"backend '{name}': qpsolvers is not installed") from exc
    if name not in _FACTORIES:
        raise SolverError(f"unknown backend '{name}'; choose one of {available_backends()}")
    try:
        return _FACTORIES[name]()
    except ImportError as exc:
        raise SolverError(f"backend '{name}' is not installed: {exc}") from exc
