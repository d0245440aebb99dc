"""The base of every behaviour: ``g(q, p) <= 0`` as barrier rows ``∇g·u <= −α g − ∂g/∂p ṗ``.

Hand-written behaviours (:mod:`qpshare.control.behaviours`) and symbolic ones
(:mod:`qpshare.control.symbolic`) both derive from :class:`BarrierBehaviour`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np
from numpy.typing import NDArray

from qpshare.control.constraints import HalfSpaces, barrier_rows
from qpshare.control.tick import Tick

__all__ = ["BarrierBehaviour", "Evaluation", "Parameters", "check_gain_weight"]

Parameters = tuple[NDArray[np.float64], NDArray[np.float64]]
Evaluation = tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]


class BarrierBehaviour(ABC):
    """A behaviour ``g(q, p) <= 0`` with its rows built as a barrier.

    Subclasses say where p comes from (:meth:`parameters`) and what g is (:meth:`evaluate`);
    they are dataclasses with the fields ``name``, ``gain`` (α [1/s]) and ``weight`` (the slack
    weight of their rows).
    """

    name: str
    gain: float
    weight: float

    @abstractmethod
    def parameters(self, tick: Tick) -> Parameters | None:
        """Parameters p and their rates ṗ this tick; None when the behaviour does not apply."""

    @abstractmethod
    def evaluate(
        self, q: NDArray[np.float64], p: NDArray[np.float64], p_dot: NDArray[np.float64]
    ) -> Evaluation:
        """Values g (k,), gradients ∇_q g (k, 2) and rates ∂g/∂p ṗ (k,) at q."""

    def rows(self, tick: Tick) -> HalfSpaces | None:
        """The barrier rows of this tick, or None when the behaviour does not apply."""
        params = self.parameters(tick)
        if params is None:
            return None
        g, grad, dg_dt = self.evaluate(tick.q, *params)
        if not (
            np.all(np.isfinite(grad)) and np.all(np.isfinite(g)) and np.all(np.isfinite(dg_dt))
        ):
            return None
        return barrier_rows(g, grad, dg_dt, self.gain, self.name, self.weight)

    def symbolic(self) -> BarrierBehaviour:
        """The same behaviour with g written in CasADi and differentiated automatically.

        Returns:
            A :class:`~qpshare.control.symbolic.SymbolicConstraint` with the same rows.
        """
        raise NotImplementedError(f"{type(self).__name__} has no symbolic form")


def check_gain_weight(gain: float, weight: float) -> None:
    """Refuse a gain α that is not positive and finite [1/s] or a weight that is not positive."""
    if not (math.isfinite(gain) and gain > 0.0):
        raise ValueError(f"gain: expected a positive number [1/s], got {gain}")
    if not (weight > 0.0):
        raise ValueError(f"weight: expected a positive slack weight, got {weight}")
