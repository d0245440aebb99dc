"""What both coordinators share: the protocol, defaults, the stop, unknown-space rows.

:mod:`qpshare.control.coordinators` is the public home of these names.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from qpshare.control.chair import ChairParams
from qpshare.control.constraints import HalfSpaces
from qpshare.control.tick import Decision, Mode, SolverInfo, Tick

__all__ = ["Coordinator", "unknown_rows"]

DEFAULT_PHI_LIMIT = 2.0 * math.pi / 3.0
DEFAULT_GAMMA_LIMIT = math.radians(170.0)
DEFAULT_DELTA = 0.5
DEFAULT_TIME_BUDGET = 0.02
"""Wall-clock time a backend may spend on one decision [s]: 40 % of a 50 ms tick."""
DEFAULT_MAX_OVERRUNS = 3
"""A backend over budget in this many decisions in a row is benched for the episode."""
_ZERO = np.zeros(2)
_ZERO.setflags(write=False)


class Coordinator(Protocol):
    """Anything that turns a tick into a decision."""

    def decide(self, tick: Tick) -> Decision:
        """The command for one tick."""
        ...


def _project_onto_line(u: NDArray[np.float64], normal: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(u·t̂) t̂`` with ``t̂ = normal⊥ / ‖normal⊥‖`` (Eqs. 6–9)."""
    t = np.array([-normal[1], normal[0]])
    t /= math.hypot(t[0], t[1])
    out: NDArray[np.float64] = float(u @ t) * t
    return out


def _stop(tick: Tick, chair: ChairParams, solver: SolverInfo, n_rows: int = 0) -> Decision:
    return Decision(_ZERO.copy(), np.zeros(2), Mode.STOPPED, (), n_rows, solver, tick.flags)


def unknown_rows(tick: Tick) -> HalfSpaces | None:
    """The rows ``n·u <= 0`` that keep the chair out of sectors its sensors cannot see.

    Args:
        tick: The tick (its ``unknown`` normals, from :mod:`qpshare.control.sensing`).

    Returns:
        Hard rows labelled "unknown", or None when every sector is seen.
    """
    n = tick.unknown
    if not len(n):
        return None
    return HalfSpaces(n, np.zeros(len(n)), ("unknown",) * len(n))


def _join(first: str, then: str) -> str:
    """Two fallback reports as one."""
    if not first or first == then:
        return then
    return f"{first}; {then}" if then else first


def _finite2(u: NDArray[np.float64]) -> bool:
    return math.isfinite(u[0]) and math.isfinite(u[1])
