"""The QP coordinator's per-tick records and the checks of its soft rows (internal).

:class:`_TickRows` holds one tick's rows as arrays, :class:`_Attempt` one certified solve of
them; both are plain classes with slots, made every tick.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from qpshare.control import _decide
from qpshare.control.constraints import HalfSpaces
from qpshare.control.tick import Mode

_MODES = _decide.MODES
_MODE_OF = tuple(Mode(m) for m in _decide.MODES)
_STATUS = {
    _decide.OPTIMAL: "optimal",
    _decide.INFEASIBLE: "infeasible",
    _decide.NUMERICAL: "numerical",
    _decide.UNCERTIFIED: "uncertified",
}
_NUMERICAL, _UNCERTIFIED = _decide.NUMERICAL, _decide.UNCERTIFIED
_NO_WEIGHT = np.zeros(0)
_NO_WEIGHT.setflags(write=False)


def _uncertified(why: int, value: float) -> str:
    """Why the exact solver's optimum failed its certificate, as :func:`certify` says it."""
    if why == _decide.NOT_FINITE:
        return "non-finite answer"
    if why == _decide.VIOLATES:
        return f"violates a row by {value:.3g}"
    return f"not optimal (KKT residual {value:.3g})"


def _kinds_present(kind: NDArray[np.int64]) -> int:
    """The kinds of a row set as bits."""
    bits = 0
    for k in set(kind.tolist()):
        bits |= 1 << k
    return bits


class _TickRows:
    """One tick's rows as arrays: every hard row, then the behaviours' (internal, per tick).

    Attributes:
        G: Rows (m, 2).
        h: Bounds (m,).
        kind: Kind of each row, an index into the coordinator's labels (m,).
        weight: Slack weight per row, ``inf`` for hard rows; empty without behaviours.
        rx: u_ref x [m/s].
        ry: u_ref y [m/s].
        base: Mode before any row acts (an index of ``_MODES``).
        stop: The stop rule fired (or a return is inside the disc).
        present: The kinds present as bits, or -1 until counted.
    """

    __slots__ = ("G", "base", "h", "kind", "present", "rx", "ry", "stop", "weight")

    def __init__(
        self,
        G: NDArray[np.float64],
        h: NDArray[np.float64],
        kind: NDArray[np.int64],
        weight: NDArray[np.float64],
        rx: float,
        ry: float,
        base: int,
        stop: bool,
    ) -> None:
        self.G, self.h, self.kind, self.weight = G, h, kind, weight
        self.rx, self.ry, self.base, self.stop = rx, ry, base, stop
        self.present = -1  # the kinds present as bits, once the compiled solve has counted them


class _Attempt:
    """One solve of a decision, certified, with its classification when optimal (internal).

    Attributes:
        ux: Answer x [m/s].
        uy: Answer y [m/s].
        status: "optimal", "infeasible", or what went wrong.
        used: Backend that answered ("trivial" when u_ref met every row).
        fallback: Fallback report, or "".
        active: Kinds binding at the answer, as bits.
        mode: Mode code (``_MODES``).
        worst: Worst violation of a hard row at the answer.
        v: ν of the answer [m/s].
        w: ω of the answer [rad/s].
        slack: Per kind, the largest slack of its soft rows (None without soft rows).
        current: The rows solved, when solved in Python (soft rows or another backend).
    """

    __slots__ = (
        "active",
        "current",
        "fallback",
        "mode",
        "slack",
        "status",
        "used",
        "ux",
        "uy",
        "v",
        "w",
        "worst",
    )

    def __init__(
        self,
        ux: float,
        uy: float,
        status: str,
        used: str,
        fallback: str,
        active: int = 0,
        mode: int = 0,
        worst: float = 0.0,
        v: float = 0.0,
        w: float = 0.0,
    ) -> None:
        self.ux, self.uy, self.status, self.used, self.fallback = ux, uy, status, used, fallback
        self.active, self.mode, self.worst, self.v, self.w = active, mode, worst, v, w
        self.slack: NDArray[np.float64] | None = None
        self.current: HalfSpaces | None = None


def _weighted_slack(rows: HalfSpaces, u: NDArray[np.float64]) -> float:
    """Σ w_k max(0, G_k u − h_k) over the soft rows, ignoring violations below 1e-9."""
    soft = rows.soft
    if not np.any(soft):
        return 0.0
    excess = rows.residual(u)[soft]
    excess = np.where(excess > 1e-9 * (1.0 + np.abs(rows.h[soft])), excess, 0.0)
    return float(rows.weight[soft] @ excess)


def _zero_slack_is_optimal(
    rows: HalfSpaces, u: NDArray[np.float64], r: NDArray[np.float64]
) -> bool:
    """Whether u, optimal with every row hard, is also optimal when soft rows have slacks.

    At u the multipliers λ of the binding rows solve ``r − u = Σ λ_i G_i``; u is optimal with
    slacks too when every λ_i of a soft row is at most its weight.  True when no soft row
    binds; False, leaving it to SlackQP, when more than two rows bind or they are dependent.
    """
    binding = rows.residual(u) > -1e-9 * (1.0 + np.abs(rows.h))
    if not np.any(binding & rows.soft):
        return True
    A = rows.G[binding]
    if len(A) > 2:
        return False
    step = r - u
    lam, _, rank, _ = np.linalg.lstsq(A.T, step, rcond=None)
    if rank < len(A) or not np.allclose(
        A.T @ lam, step, rtol=0.0, atol=1e-9 * (1.0 + np.abs(step).max())
    ):
        return False
    return bool(np.all(lam >= -1e-9) and np.all(lam <= rows.weight[binding]))
