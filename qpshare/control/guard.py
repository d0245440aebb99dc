"""A QP backend behind a guard: private copies, a certificate, a time budget, a fallback.

:class:`GuardedSolver` is how a coordinator asks a backend for an answer.  The backend gets
copies of the problem it may scribble on; its answer is certified on the originals
(:func:`~qpshare.control.certificate.certify`: finite, within every row, optimal).  A backend
that fails any of it, raises, returns something else than a
:class:`~qpshare.control.solvers.QPResult`, or takes longer than the budget of one decision is
replaced by the exact solver for that decision, and the fallback says why; one over budget in
``max_overruns`` decisions in a row is benched until :meth:`GuardedSolver.reset`.  The exact
solver's answer is certified too: when it cannot be, the result is not optimal and the
coordinator gives way or stops.  A backend cannot be interrupted: the budget is checked when it
returns.
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import NDArray

from qpshare.control.certificate import certify
from qpshare.control.solvers import Backend, ExactBackend, QPResult

__all__ = ["GuardedSolver"]

_ZERO = np.zeros(2)
_ZERO.setflags(write=False)


class GuardedSolver:
    """A backend behind the guard of the module docstring.

    Args:
        backend: The backend.
        time_budget: Wall-clock time the backend may spend on one decision [s]; None for no limit.
        max_overruns: Decisions over budget in a row after which the backend is benched.
    """

    def __init__(self, backend: Backend, time_budget: float | None, max_overruns: int) -> None:
        self.backend = backend
        self.time_budget = time_budget
        self.max_overruns = max_overruns
        self._exact = ExactBackend()
        # the compiled exact solver is trusted: no copies, no clock
        self.trusted = type(backend) is ExactBackend
        self.reset()

    def reset(self) -> None:
        """Start an episode: nothing is benched."""
        self._overruns = 0
        self._benched = ""
        self._spent = 0.0
        self._over = False

    @property
    def benched(self) -> str:
        """Why the backend is benched, or "" when it is not."""
        return self._benched

    def start_decision(self) -> None:
        """A decision starts: its budget is whole again."""
        self._spent = 0.0
        self._over = False

    def end_decision(self) -> None:
        """A decision ends: count it if the backend overran, bench the backend if it keeps on."""
        if not self._over:
            self._overruns = 0
            return
        self._overruns += 1
        if self._overruns >= self.max_overruns and not self._benched:
            self._benched = f"benched: over budget in {self._overruns} decisions in a row"

    def solve(
        self, G: NDArray[np.float64], h: NDArray[np.float64], r: NDArray[np.float64]
    ) -> tuple[QPResult, str, str]:
        """A certified answer: (result, backend used, fallback report or "")."""
        if self.trusted:
            res, problem = self.exact(G, h, r)
            ok = not problem or res.status == "infeasible"
            return res, "exact", "" if ok else f"exact ({problem})"
        if self._benched:
            problem = self._benched
        elif self.time_budget is not None and self._spent > self.time_budget:
            problem = "over budget"
        else:
            answer = self._ask(G, h, r)
            if isinstance(answer, QPResult):
                return answer, self.backend.name, ""
            problem = answer
        res, _ = self.exact(G, h, r)  # not optimal unless certified
        return res, "exact", f"exact ({problem})"

    def exact(
        self, G: NDArray[np.float64], h: NDArray[np.float64], r: NDArray[np.float64]
    ) -> tuple[QPResult, str]:
        """The exact solver's answer and "" when certified, else a result that is not optimal."""
        try:
            res = self._exact.solve(G, h, r)
        except Exception as exc:  # never expected; the chair stops rather than crash
            return QPResult(_ZERO.copy(), "error"), f"exact solver: {type(exc).__name__}: {exc}"
        if res.status != "optimal":
            return res, res.status
        problem = certify(res.u, G, h, r)
        if problem:
            return QPResult(_ZERO.copy(), "uncertified"), problem
        return res, ""

    def _ask(
        self, G: NDArray[np.float64], h: NDArray[np.float64], r: NDArray[np.float64]
    ) -> QPResult | str:
        """The backend's certified answer, or why there is none."""
        Gc, hc, rc = G.copy(), h.copy(), r.copy()
        t0 = time.perf_counter()
        try:
            res: object = self.backend.solve(Gc, hc, rc)
        except Exception as exc:  # a backend may fail in any way; the exact solver stands in
            res = exc
        self._spent += time.perf_counter() - t0
        if isinstance(res, Exception):
            return f"{type(res).__name__}: {res}"
        if self.time_budget is not None and self._spent > self.time_budget:
            self._over = True
            return f"over budget: {1e3 * self._spent:.3g} ms > {1e3 * self.time_budget:.3g} ms"
        if not isinstance(res, QPResult):
            return f"returned {type(res).__name__}, not a QPResult"
        if not (np.array_equal(Gc, G) and np.array_equal(hc, h) and np.array_equal(rc, r)):
            return "mutated its inputs"
        if res.status != "optimal":
            return str(res.status)
        try:
            problem = certify(res.u, G, h, r)
        except Exception as exc:  # a malformed answer (wrong shape or type)
            problem = f"malformed answer: {type(exc).__name__}"
        if problem:
            return problem
        return QPResult(np.array(res.u, dtype=float).reshape(2), "optimal")
