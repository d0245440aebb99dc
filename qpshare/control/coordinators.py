"""Input coordinators: the paper's heuristic (Fig. 6) and the solver-backed QP.

Both take a :class:`~qpshare.control.tick.Tick` and answer a
:class:`~qpshare.control.tick.Decision`; neither knows the simulator.

The QP is ``min ½‖u − u_ref‖²`` subject to the goal row (unless the user's input is persistent),
one row per active obstacle return, and the rows of any other behaviour; ``u_ref`` is the user's
velocity when there is one, else the planner's, else 0.  Behaviour rows are soft: where they
conflict with the safety rows (obstacles, speed and acceleration limits) they give way through a
heavily weighted slack, which the decision reports; the goal row in turn gives way to them (it
is dropped when that lets the behaviours give way less).  When even the hard rows have no
solution they give way in a fixed order — acceleration limits, then the goal row — and the
chair stops if the safety rows alone cannot be met.

Both coordinators share the safety layer of :mod:`qpshare.control.sensing`: a tick with a fault
(a stale or failed sensor, a lost pose) stops the chair with ``Mode.FAULT``, and the rows of
unknown space (``tick.unknown``) are hard rows of the QP and a projection after Fig. 6's rules.
Every answer is certified (:func:`~qpshare.control.solvers.certify`) on the coordinator's own
copy of the problem; nothing that is not finite and within the hard rows is returned as
``status="optimal"``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from qpshare.control._decide import classify, solve_rows
from qpshare.control._qp_records import (
    _MODE_OF,
    _MODES,
    _NO_WEIGHT,
    _NUMERICAL,
    _STATUS,
    _UNCERTIFIED,
    _Attempt,
    _kinds_present,
    _TickRows,
    _uncertified,
    _weighted_slack,
    _zero_slack_is_optimal,
)
from qpshare.control._rows import ACCELERATION, GOAL, LABELS, tick_rows
from qpshare.control.chair import ChairParams
from qpshare.control.constraints import (
    DEFAULT_C_MIN,
    DEFAULT_SLACK_WEIGHT,
    Constraint,
    HalfSpaces,
    ObstacleConstraint,
)
from qpshare.control.coordinators_base import (
    _ZERO,
    DEFAULT_DELTA,
    DEFAULT_GAMMA_LIMIT,
    DEFAULT_MAX_OVERRUNS,
    DEFAULT_PHI_LIMIT,
    DEFAULT_TIME_BUDGET,
    Coordinator,
    _join,
    _stop,
    unknown_rows,
)
from qpshare.control.coordinators_paper import PaperCoordinator
from qpshare.control.guard import GuardedSolver
from qpshare.control.solvers import (
    ANSWER_TOLERANCE,
    DEFAULT_BACKEND,
    Backend,
    QPResult,
    SlackQP,
    check_answer,
    make_backend,
)
from qpshare.control.tick import (
    Decision,
    Mode,
    SolverInfo,
    Tick,
    fault_decision,
    trusted_decision,
)
from qpshare.errors import InputError

__all__ = ["Coordinator", "PaperCoordinator", "QPCoordinator", "QPProblem", "unknown_rows"]


@dataclass(frozen=True)
class QPProblem:
    """One tick's QP, built but not solved: ``min ½‖u − u_ref‖² s.t. rows``.

    Attributes:
        u_ref: The reference velocity [m/s].
        rows: Every row, labelled by behaviour.
        base_mode: The mode before any row acts (idle, autonomous, manual, goal_dropped).
        stop: The paper's stop rule fired (the answer is 0 whatever the rows).
    """

    u_ref: NDArray[np.float64]
    rows: HalfSpaces
    base_mode: Mode
    stop: bool = False


@dataclass
class QPCoordinator:
    """The solver-backed coordinator of DESIGN §2.

    Every backend answer is checked on the coordinator's own copy of the problem (the backend
    gets copies it may scribble on) for what it claims: finite, within every row, and optimal
    (:func:`~qpshare.control.solvers.certify`).  A backend that fails any of it, raises, returns
    something else than a :class:`~qpshare.control.solvers.QPResult`, or takes longer than
    ``time_budget`` in one decision is replaced by the exact solver for that decision, and the
    decision says why (``solver.fallback``); one over budget in ``max_overruns`` decisions in a
    row is benched, replaced by the exact solver until :meth:`reset`.  The exact solver's answer
    is certified the same way; when it cannot be, the chair stops.  A backend cannot be
    interrupted: the budget is checked when it returns.

    Attributes:
        delta: Activation distance δ [m].
        phi_limit: Persistence cone ϕ_limit [rad].
        gamma_limit: Stop cone γ_limit [rad] (with ``stop_rule="paper"``).
        chair: The chair.
        stop_rule: "paper" stops when u_ref lies in the γ_limit cone of the closest active
            return ("the obstacle" of Fig. 6); "none" leaves it to the rows.
        speed_limits: Add |v| <= v_max, |ω| <= ω_max and the acceleration limits as rows.
        barrier_gain: α of the obstacle rows' barrier relaxation [1/s]; 0 for the paper's rows.
        c_min: Clearance kept by the barrier [m].
        backend: Backend name (see :mod:`qpshare.control.solvers`) or a backend object.
        behaviours: Extra constraint behaviours (formation, corridor, ...); their rows are
            soft: they give way to the hard rows through a weighted slack (see
            :class:`~qpshare.control.solvers.SlackQP`), and
            :attr:`~qpshare.control.tick.Decision.slack` reports by how much.
        time_budget: Wall-clock time the backend may spend on one decision [s]; None for no
            limit.
        max_overruns: Decisions over budget in a row after which the backend is benched.
    """

    delta: float = DEFAULT_DELTA
    phi_limit: float = DEFAULT_PHI_LIMIT
    gamma_limit: float = DEFAULT_GAMMA_LIMIT
    chair: ChairParams = field(default_factory=ChairParams)
    stop_rule: Literal["paper", "none"] = "paper"
    speed_limits: bool = False
    barrier_gain: float = 0.0
    c_min: float = DEFAULT_C_MIN
    backend: str | Backend = DEFAULT_BACKEND
    behaviours: Sequence[Constraint] = ()
    time_budget: float | None = DEFAULT_TIME_BUDGET
    max_overruns: int = DEFAULT_MAX_OVERRUNS

    def __post_init__(self) -> None:
        if self.stop_rule not in ("paper", "none"):
            raise ValueError(f"stop_rule: expected 'paper' or 'none', got {self.stop_rule!r}")
        if self.time_budget is not None and not self.time_budget > 0.0:
            raise InputError(f"time_budget: expected a positive time [s], got {self.time_budget}")
        if not self.max_overruns >= 1:
            raise InputError(f"max_overruns: expected at least 1, got {self.max_overruns}")
        backend = make_backend(self.backend) if isinstance(self.backend, str) else self.backend
        self._guard = GuardedSolver(backend, self.time_budget, self.max_overruns)
        self._slack = SlackQP()
        self._obstacles = ObstacleConstraint(self.chair, self.delta, self.barrier_gain, self.c_min)
        chair = self.chair
        # the constants of the rows, fixed at construction like the constraint objects above
        self._params = np.array(
            [
                chair.radius,
                self.delta,
                self.barrier_gain,
                self.c_min,
                self.phi_limit,
                chair.d,
                chair.v_max,
                chair.omega_max,
                chair.a_max,
                chair.alpha_max,
                self.gamma_limit,
            ],
            dtype=float,
        )
        self._names: list[str] = list(LABELS)
        self._kinds = {label: k for k, label in enumerate(LABELS)}
        self._active_cache: dict[int, tuple[str, ...]] = {}
        self.reset()

    @property
    def _fast(self) -> bool:
        """Whether the backend is the trusted exact solver, solved in one compiled call."""
        return self._guard.trusted

    def reset(self) -> None:
        """Start an episode: the backend is no longer benched."""
        self._guard.reset()

    @property
    def benched(self) -> str:
        """Why the backend is benched for the episode, or "" when it is not."""
        return self._guard.benched

    def _rows(self, tick: Tick) -> _TickRows:
        """The rows of a tick as arrays, tagged by kind (built in one compiled call)."""
        q, g, uh, nu = tick.q, tick.grad_phi, tick.u_h, tick.nu_prev
        dt = float(tick.dt)
        G, h, kind, rx, ry, base, stop = tick_rows(
            float(q[0]),
            float(q[1]),
            float(tick.theta),
            g is not None,
            0.0 if g is None else float(g[0]),
            0.0 if g is None else float(g[1]),
            uh is not None,
            0.0 if uh is None else float(uh[0]),
            0.0 if uh is None else float(uh[1]),
            tick.obstacles,
            tick.unknown,
            float(nu[0]),
            float(nu[1]),
            dt,
            # the QP's rows protect the disc over the sweep alone, whatever the tick's length
            self._obstacles.turn(),
            self.speed_limits,
            self.stop_rule == "paper",
            self._params,
        )
        weight = _NO_WEIGHT
        if self.behaviours:
            G, h, kind, weight = self._behaviour_rows(tick, G, h, kind)
        stop = stop or tick.stops
        return _TickRows(G, h, kind, weight, rx, ry, base, stop)

    def _behaviour_rows(
        self,
        tick: Tick,
        G: NDArray[np.float64],
        h: NDArray[np.float64],
        kind: NDArray[np.int64],
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64], NDArray[np.float64]]:
        """The hard rows with every behaviour's rows after them, as soft rows."""
        Gs, hs, ks = [G], [h], [kind]
        ws = [np.full(len(h), np.inf)]
        for b in self.behaviours:
            rows = b.rows(tick)
            if rows is None:
                continue
            # a behaviour never makes a hard row: it gives way to safety
            ws.append(np.where(rows.soft, rows.weight, DEFAULT_SLACK_WEIGHT))
            Gs.append(rows.G)
            hs.append(rows.h)
            ks.append(np.array([self._kind(label) for label in rows.labels], dtype=np.int64))
        if len(Gs) == 1:  # no behaviour applies this tick: every row is hard
            return G, h, kind, _NO_WEIGHT
        return (
            np.ascontiguousarray(np.concatenate(Gs)),
            np.concatenate(hs),
            np.concatenate(ks),
            np.concatenate(ws),
        )

    def _kind(self, label: str) -> int:
        """The kind index of a row label (a behaviour's labels get the next free ones)."""
        k = self._kinds.get(label)
        if k is None:
            k = len(self._names)
            if k >= 63:
                raise InputError("QPCoordinator: more than 58 distinct behaviour row labels")
            self._names.append(label)
            self._kinds[label] = k
        return k

    def build(self, tick: Tick) -> QPProblem:
        """The QP of a tick, for inspection or for solving elsewhere."""
        rows = self._rows(tick)
        labels = tuple(self._names[k] for k in rows.kind)
        weight = rows.weight if len(rows.weight) else np.zeros(0)
        half = HalfSpaces(rows.G, rows.h, labels, weight)
        return QPProblem(np.array([rows.rx, rows.ry]), half, Mode(_MODES[rows.base]), rows.stop)

    def _active(self, bits: int) -> tuple[str, ...]:
        """The sorted labels of the kinds in a bit mask."""
        out = self._active_cache.get(bits)
        if out is None:
            out = tuple(sorted(self._names[k] for k in range(len(self._names)) if bits >> k & 1))
            self._active_cache[bits] = out
        return out

    def _solve(self, rows: HalfSpaces, r: NDArray[np.float64]) -> tuple[QPResult, str, str]:
        """Solve with the backend, check, fall back to exact: (result, backend used, fallback)."""
        G, h = rows.G, rows.h
        if not len(rows) or not check_answer(r, G, h, tol=0.0):
            return QPResult(r.copy(), "optimal"), "trivial", ""
        return self._guard.solve(G, h, r)

    def _solve_soft(self, rows: HalfSpaces, r: NDArray[np.float64]) -> tuple[QPResult, str, str]:
        """Solve with the behaviours' rows given a slack where they must give way.

        All rows are first tried as hard rows with the backend.  That answer is also the
        answer with slacks (every slack 0) when the multipliers of the rows binding there are
        each at most its row's slack weight (the optimality conditions of
        :class:`~qpshare.control.solvers.SlackQP` at zero slack).  Otherwise the problem with slacks
        goes to SlackQP, whose answer is checked against the hard rows.
        """
        res, used, fallback = self._solve(rows, r)
        soft = rows.soft
        if not soft.any():
            return res, used, fallback
        if res.status == "optimal" and _zero_slack_is_optimal(rows, res.u, r):
            return res, used, fallback
        try:
            lifted = self._slack.solve(rows.G, rows.h, rows.weight, r)
            problem = "" if lifted.status == "optimal" else lifted.status
            hard = ~soft
            if not problem:
                problem = check_answer(lifted.u, rows.G[hard], rows.h[hard])
        except Exception as exc:  # DAQP may fail in any way; the all-hard answer stands in
            lifted, problem = None, f"{type(exc).__name__}: {exc}"
        if lifted is not None and not problem:
            return QPResult(lifted.u, "optimal"), self._slack.name, fallback
        if res.status == "optimal":
            return res, used, fallback or f"all rows hard ({problem})"
        if problem == "infeasible":
            return QPResult(_ZERO.copy(), "infeasible"), self._slack.name, fallback
        # the slack problem failed and the rows cannot all be met: behaviours give way entirely
        res, used, fb = self._solve(rows.select(~soft), r)
        return res, used, fallback or fb or f"behaviours dropped ({problem})"

    def decide(self, tick: Tick) -> Decision:
        """The command for one tick."""
        if tick.faults:
            return fault_decision(tick, self._guard.backend.name)
        self._guard.start_decision()
        try:
            return self._decide(tick)
        finally:
            self._guard.end_decision()

    def _attempt(self, rows: _TickRows, drop: int, theta: float) -> _Attempt:
        """Solve the rows not left out by ``drop`` (kinds as bits), certified, and classify."""
        if self._fast and not len(rows.weight):
            solved = solve_rows(
                rows.G, rows.h, rows.kind, drop, rows.rx, rows.ry, rows.base, theta, self.chair.d
            )
            ux, uy, status, trivial, why, value, rows.present, active, mode, worst, v, w = solved
            fallback = ""
            if status == _NUMERICAL:
                fallback = "exact (numerical)"
            elif status == _UNCERTIFIED:
                fallback = f"exact ({_uncertified(why, value)})"
            used = "trivial" if trivial else "exact"
            return _Attempt(ux, uy, _STATUS[status], used, fallback, active, mode, worst, v, w)
        keep = (np.right_shift(drop, rows.kind) & 1) == 0
        labels = tuple(self._names[k] for k in rows.kind[keep])
        weight = rows.weight[keep] if len(rows.weight) else np.zeros(0)
        current = HalfSpaces(rows.G[keep], rows.h[keep], labels, weight)
        r = np.array([rows.rx, rows.ry])
        res, used, fallback = self._solve_soft(current, r)
        u = np.asarray(res.u, dtype=float).reshape(2)
        out = _Attempt(float(u[0]), float(u[1]), res.status, used, fallback)
        if res.status == "optimal":
            out.slack = np.zeros(len(self._names))
            out.active, out.mode, out.worst, out.v, out.w = classify(
                rows.G,
                rows.h,
                rows.kind,
                rows.weight,
                drop,
                out.ux,
                out.uy,
                rows.rx,
                rows.ry,
                rows.base,
                theta,
                self.chair.d,
                out.slack,
            )
            out.current = current
        return out

    def _decide(self, tick: Tick) -> Decision:
        t0 = time.perf_counter()
        rows = self._rows(tick)
        n_rows = len(rows.h)
        if rows.stop:
            info = SolverInfo(self._guard.backend.name, "stop rule", time.perf_counter() - t0)
            return _stop(tick, self.chair, info, n_rows)
        theta = float(tick.theta)
        relaxed: tuple[str, ...] = ()
        drop = 0
        att = self._attempt(rows, drop, theta)
        fallback = att.fallback
        if att.status != "optimal":
            # Give way in order: acceleration limits, then the goal row.
            present = rows.present if rows.present >= 0 else _kinds_present(rows.kind)
            for kind in (ACCELERATION, GOAL):
                if not present >> kind & 1:
                    continue
                drop |= 1 << kind
                relaxed = (*relaxed, LABELS[kind])
                att = self._attempt(rows, drop, theta)
                fallback = _join(fallback, att.fallback)
                if att.status == "optimal":
                    break
            else:
                info = SolverInfo(att.used, att.status, time.perf_counter() - t0, "stop", relaxed)
                return _stop(tick, self.chair, info, n_rows)
        if att.current is not None and np.any(att.current.soft):
            att, fallback, relaxed = self._behaviours_outrank_goal(
                rows, drop, theta, att, fallback, relaxed
            )
        if not (math.isfinite(att.ux) and math.isfinite(att.uy)):
            unsafe = "non-finite answer"
        elif att.worst > ANSWER_TOLERANCE:
            unsafe = f"violates a row by {att.worst:.3g}"
        else:
            unsafe = ""
        if unsafe:  # never expected: every path above checked its answer
            info = SolverInfo(att.used, unsafe, time.perf_counter() - t0, "stop", relaxed)
            return _stop(tick, self.chair, info, n_rows)
        slack: dict[str, float] = {}
        if att.slack is not None:
            for k in np.flatnonzero(att.slack > 0.0):
                slack[self._names[k]] = float(att.slack[k])
        u = np.array([att.ux, att.uy])
        nu = np.array([att.v, att.w])
        return trusted_decision(
            u,
            nu,
            _MODE_OF[att.mode],
            self._active(att.active),
            n_rows,
            att.used,
            "optimal",
            time.perf_counter() - t0,
            fallback,
            relaxed,
            tick.flags,
            slack,
        )

    def _behaviours_outrank_goal(
        self,
        rows: _TickRows,
        drop: int,
        theta: float,
        att: _Attempt,
        fallback: str,
        relaxed: tuple[str, ...],
    ) -> tuple[_Attempt, str, tuple[str, ...]]:
        """Drop the goal row when that lets the behaviours give way less."""
        current = att.current
        assert current is not None
        u = np.array([att.ux, att.uy])
        gave_way = _weighted_slack(current, u)
        if not gave_way > 0.0:
            return att, fallback, relaxed
        goal = np.asarray(current.labels) == "goal"
        if not np.any(goal & (current.residual(u) > -1e-9)):
            return att, fallback, relaxed
        other = self._attempt(rows, drop | 1 << GOAL, theta)
        if (
            other.status == "optimal"
            and other.current is not None
            and _weighted_slack(other.current, np.array([other.ux, other.uy])) < gave_way
        ):
            return other, _join(fallback, other.fallback), (*relaxed, "goal")
        return att, fallback, relaxed
