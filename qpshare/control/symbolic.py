"""Symbolic behaviours: write ``g(q, p) <= 0`` in CasADi, get the barrier rows generated.

The researcher gives g as a CasADi expression of a 2-vector symbol q (the controlled point) and
a parameter symbol p, plus a function that reads p and its rate ṗ off each tick.  CasADi
differentiates g once, at construction, into one :class:`casadi.Function` returning g, ∇_q g
and ∂g/∂p ṗ; each tick only evaluates it, through CasADi's buffer interface (about half a
microsecond, against some 30 µs for an ordinary call from Python).  The rows are then those of
every barrier behaviour, ``∇_q g·u <= −α g − ∂g/∂p ṗ``
(see :class:`~qpshare.control.behaviours.BarrierBehaviour`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from qpshare.control.barrier import BarrierBehaviour, Evaluation, Parameters
from qpshare.control.constraints import DEFAULT_SLACK_WEIGHT
from qpshare.control.tick import Tick

__all__ = ["SymbolicConstraint"]

Binder = Callable[[Tick], tuple[ArrayLike, ArrayLike] | None]


def _is_symbol(x: Any, size: int | None = None) -> bool:
    return (
        isinstance(x, ca.SX)
        and x.is_valid_input()
        and x.size2() == 1
        and (size is None or x.numel() == size)
    )


class SymbolicConstraint(BarrierBehaviour):
    """A behaviour from a CasADi expression ``g(q, p) <= 0``.

    Args:
        name: Row label.
        g: Expression (scalar or column) in q and p; one row per entry.
        q: The 2-vector symbol of the controlled point (``ca.SX.sym("q", 2)``); expressions are
            SX, CasADi's scalar graphs, which suit small functions evaluated often.
        p: A column symbol of the parameters, or None when g depends on q alone.
        bind: Reads (p, ṗ) off a tick, or None when the behaviour does not apply; may be None
            when there is no p.
        gain: Barrier gain α [1/s].
        weight: Slack weight of the rows.

    Raises:
        ValueError: q or p is not a plain symbol of the right shape, g is not a column, or g
            depends on a symbol other than q and p.
    """

    def __init__(
        self,
        name: str,
        g: ca.SX,
        q: ca.SX,
        p: ca.SX | None = None,
        bind: Binder | None = None,
        gain: float = 1.0,
        weight: float = DEFAULT_SLACK_WEIGHT,
    ) -> None:
        if not _is_symbol(q, 2):
            raise ValueError(f"{name}: q must be a 2-vector symbol, e.g. ca.SX.sym('q', 2)")
        if p is None:
            p = ca.SX.sym("p", 0)
        elif not _is_symbol(p):
            raise ValueError(f"{name}: p must be a column symbol, e.g. ca.SX.sym('p', 3)")
        if p.numel() and bind is None:
            raise ValueError(f"{name}: a behaviour with parameters needs bind(tick) -> (p, p_dot)")
        if not isinstance(g, ca.SX) or g.size2() != 1:
            raise ValueError(f"{name}: g must be a column ca.SX expression")
        if not (gain > 0.0) or not (weight > 0.0):
            raise ValueError(f"{name}: gain and weight must be positive, got {gain}, {weight}")
        p_dot = ca.SX.sym("p_dot", p.numel())
        try:
            self._f = ca.Function(
                name,
                [q, p, p_dot],
                [g, ca.jacobian(g, q), ca.jtimes(g, p, p_dot)],
                ["q", "p", "p_dot"],
                ["g", "grad", "dg_dt"],
            )
        except RuntimeError as exc:
            raise ValueError(f"{name}: g may depend on q and p only ({exc})") from None
        x = ca.vertcat(q, p, p_dot)
        packed = ca.Function(
            f"{name}_packed",
            [x],
            [ca.vertcat(g, ca.vec(ca.jacobian(g, q)), ca.jtimes(g, p, p_dot))],
        )
        if packed.has_free():
            raise ValueError(f"{name}: g may depend on q and p only")
        self._packed = packed
        self._in = np.zeros(2 + 2 * p.numel())
        self._out = np.zeros(4 * g.numel())
        buffer, self._run = packed.buffer()
        # CasADi 3.8's stubs ask for a byte count that its runtime does not accept
        buffer.set_arg(0, memoryview(self._in))  # type: ignore[call-arg, arg-type]
        buffer.set_res(0, memoryview(self._out))  # type: ignore[call-arg, arg-type]
        self._buffer = buffer
        self.name = name
        self.gain = float(gain)
        self.weight = float(weight)
        self.n_rows = int(g.numel())
        self.n_params = int(p.numel())
        self._bind = bind

    @property
    def function(self) -> ca.Function:
        """The generated ``(q, p, ṗ) -> (g, ∇_q g, ∂g/∂p ṗ)``."""
        return self._f

    def parameters(self, tick: Tick) -> Parameters | None:
        """(p, ṗ) from the binder, or None when it says the behaviour does not apply."""
        if self._bind is None:
            return np.zeros(0), np.zeros(0)
        bound = self._bind(tick)
        if bound is None:
            return None
        p, p_dot = (np.asarray(v, dtype=float).reshape(-1) for v in bound)
        if p.shape != (self.n_params,) or p_dot.shape != (self.n_params,):
            raise ValueError(
                f"{self.name}: bind returned {p.shape} and {p_dot.shape}, expected "
                f"({self.n_params},) twice"
            )
        return p, p_dot

    def evaluate(
        self, q: NDArray[np.float64], p: NDArray[np.float64], p_dot: NDArray[np.float64]
    ) -> Evaluation:
        """Values g (k,), gradients ∇_q g (k, 2) and rates ∂g/∂p ṗ (k,) from the function."""
        k, n = self.n_rows, self.n_params
        x = self._in
        x[0:2] = q
        x[2 : 2 + n] = p
        x[2 + n :] = p_dot
        self._run()
        out = self._out
        return out[:k].copy(), out[k : 3 * k].reshape(2, k).T.copy(), out[3 * k :].copy()
