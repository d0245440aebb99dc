"""No coordinator at all: the stick goes straight to the chair (to feel what the filter adds)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from qpshare.control.chair import ChairParams, J_inv
from qpshare.control.tick import Decision, Mode, SolverInfo, Tick

__all__ = ["PassThrough"]


@dataclass(frozen=True)
class PassThrough:
    """Commands exactly the user's u_h (and stops with the stick at rest); ignores the goal.

    Attributes:
        chair: The chair (the offset d of its controlled point).
    """

    chair: ChairParams = field(default_factory=ChairParams)

    def decide(self, tick: Tick) -> Decision:
        """The command u = u_h, ν = J(θ)⁻¹ u_h; at rest without input."""
        if tick.u_h is None:
            return Decision(np.zeros(2), np.zeros(2), Mode.IDLE, (), 0, SolverInfo("none"))
        u = np.array(tick.u_h, dtype=float)
        nu = J_inv(tick.theta, self.chair.d) @ u
        return Decision(u, nu, Mode.MANUAL, (), 0, SolverInfo("none"), tick.flags)
