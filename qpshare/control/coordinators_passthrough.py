"""A coordinator that filters nothing: the user's command (or the planner's) goes to the motors.

It is the control arm of the safety figures (issue 11): the same users, maps and seeds with
no safety layer show how many collisions the layer prevents; with ``follow_plan=False`` it is
the drive's "none" (the stick straight to the chair) and the unfiltered Gymnasium environment.
Never use it on a chair.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from qpshare.control.chair import ChairParams, J_inv
from qpshare.control.tick import Decision, Mode, SolverInfo, Tick

__all__ = ["PassThroughCoordinator"]


@dataclass(frozen=True)
class PassThroughCoordinator:
    """The user's u_h when the user pushes the stick, else the planner's u_φ, else rest.

    Attributes:
        chair: The chair (its offset d, to turn u into ν).
        follow_plan: Without user input, follow the planner's u_φ; False rests instead.
    """

    chair: ChairParams = field(default_factory=ChairParams)
    follow_plan: bool = True

    def decide(self, tick: Tick) -> Decision:
        """The command of the tick, unfiltered."""
        if tick.u_h is not None:
            u, mode = tick.u_h.copy(), Mode.MANUAL
        elif self.follow_plan and tick.u_phi is not None:
            u, mode = tick.u_phi.copy(), Mode.AUTONOMOUS
        else:
            u, mode = np.zeros(2), Mode.IDLE
        nu = J_inv(tick.theta, self.chair.d) @ u
        return Decision(u, nu, mode, (), 0, SolverInfo("passthrough"), tick.flags)
