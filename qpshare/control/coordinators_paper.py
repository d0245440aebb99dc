"""The paper's heuristic coordinator (Fig. 6, with its missing ``else`` restored).

It shares the safety layer of :mod:`qpshare.control.sensing` with the QP coordinator (see
:mod:`qpshare.control.coordinators`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from qpshare.control.chair import ChairParams, J_inv
from qpshare.control.constraints import HalfSpaces, ObstacleConstraint, angle_between
from qpshare.control.coordinators_base import (
    _ZERO,
    DEFAULT_DELTA,
    DEFAULT_GAMMA_LIMIT,
    DEFAULT_PHI_LIMIT,
    _finite2,
    _project_onto_line,
    _stop,
    unknown_rows,
)
from qpshare.control.solvers import ExactBackend, certify, check_answer
from qpshare.control.tick import Decision, Mode, SolverInfo, Tick, fault_decision, trusted_decision

__all__ = ["PaperCoordinator"]


@dataclass
class PaperCoordinator:
    """Fig. 6 of the paper, with its missing ``else`` restored (DESIGN §1).

    The closest active return is "the obstacle".  The command is not clipped to the chair's
    limits here: that is the motor controller's job (:func:`~qpshare.control.chair.apply_limits`).

    Attributes:
        delta: Activation distance δ [m].
        phi_limit: Persistence cone ϕ_limit [rad].
        gamma_limit: Stop cone γ_limit [rad].
        chair: The chair.
    """

    delta: float = DEFAULT_DELTA
    phi_limit: float = DEFAULT_PHI_LIMIT
    gamma_limit: float = DEFAULT_GAMMA_LIMIT
    chair: ChairParams = field(default_factory=ChairParams)

    def __post_init__(self) -> None:
        self._exact = ExactBackend()
        self._obstacles = ObstacleConstraint(self.chair, self.delta)

    def decide(self, tick: Tick) -> Decision:
        """The command for one tick."""
        t0 = time.perf_counter()
        if tick.faults:
            return fault_decision(tick, "heuristic")
        if tick.stops:
            return _stop(tick, self.chair, SolverInfo("heuristic", "heuristic"))
        u_bar = _ZERO.copy()
        mode = Mode.IDLE
        active: list[str] = []
        u_phi = tick.u_phi
        if u_phi is not None:
            if tick.u_h is not None:
                phi = angle_between(tick.u_h, u_phi) if np.any(tick.u_h) else 0.0
                if math.pi / 2 < phi < self.phi_limit:
                    u_bar = _project_onto_line(tick.u_h, tick.grad_phi)  # type: ignore[arg-type]
                    mode = Mode.GOAL_PROJECTED
                    active.append("goal")
                else:
                    u_bar = tick.u_h.copy()
                    mode = Mode.GOAL_DROPPED if phi >= self.phi_limit else Mode.MANUAL
            else:
                u_bar = u_phi.copy()
                mode = Mode.AUTONOMOUS
        elif tick.u_h is not None:
            u_bar = tick.u_h.copy()
            mode = Mode.MANUAL
        obstacles = self._obstacles
        if obstacles.delta != self.delta or obstacles.chair is not self.chair:
            obstacles = self._obstacles = ObstacleConstraint(self.chair, self.delta)
        grad, clearance = obstacles.active(tick)
        grad_g = None
        if len(clearance) and np.any(u_bar):
            grad_g = grad[int(np.argmin(clearance))]
            gamma = angle_between(u_bar, -grad_g)
            if math.pi / 2 < gamma < self.gamma_limit:
                u_bar = _project_onto_line(u_bar, grad_g)
                mode = Mode.OBSTACLE_PROJECTED
                active.append("obstacle")
            elif gamma >= self.gamma_limit:
                u_bar = _ZERO.copy()
                mode = Mode.STOPPED
        n_rows = 0
        unknown = unknown_rows(tick)
        if unknown is not None and check_answer(u_bar, unknown.G, unknown.h, tol=0.0):
            # the safety layer's rows: the nearest command that keeps out of unseen space, and
            # that closes on "the obstacle" no faster than Fig. 6's command did
            if grad_g is not None:
                closing = max(0.0, float(grad_g @ u_bar))
                unknown = HalfSpaces.stack(
                    [unknown, HalfSpaces(grad_g.reshape(1, 2), np.array([closing]), ("obstacle",))]
                )
            n_rows = len(unknown)
            res = self._exact.solve(unknown.G, unknown.h, u_bar)
            ok = res.status == "optimal" and not certify(res.u, unknown.G, unknown.h, u_bar)
            u_bar = res.u if ok else _ZERO.copy()
            mode = Mode.OBSTACLE_PROJECTED
            active.append("unknown")
            if not np.any(u_bar):
                mode = Mode.STOPPED
        if not _finite2(u_bar):
            info = SolverInfo("heuristic", "non-finite answer", time.perf_counter() - t0, "stop")
            return _stop(tick, self.chair, info)
        nu = J_inv(tick.theta, self.chair.d) @ u_bar
        # Fig. 6 solves nothing: its status does not claim an optimum
        return trusted_decision(
            u_bar,
            nu,
            mode,
            tuple(active),
            n_rows,
            "heuristic",
            "heuristic",
            time.perf_counter() - t0,
            "",
            (),
            tick.flags,
            {},
        )
