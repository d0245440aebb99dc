"""Simulated joystick users.

A user returns the stick deflection (forward, left) in [-1, 1]² for an :class:`Observation`, or
None when the stick is at rest.  Every user is seeded through ``reset(rng)``; wrappers (noise,
tremor) pass their own generator on to the user they wrap.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "Autonomous",
    "Careless",
    "Consistent",
    "GoalDirected",
    "Noisy",
    "Observation",
    "Scripted",
    "Tremor",
    "User",
    "Wandering",
]

Stick = tuple[float, float]


@dataclass(frozen=True)
class Observation:
    """What a simulated user knows at a tick.

    Attributes:
        time: Time [s].
        pose: Axle pose (x [m], y [m], θ [rad]).
        q: Controlled point [m].
        plan_direction: Unit vector of −∇φ at q, or None without a goal.
    """

    time: float
    pose: NDArray[np.float64]
    q: NDArray[np.float64]
    plan_direction: NDArray[np.float64] | None = None


def _toward(obs: Observation, direction: NDArray[np.float64], gain: float) -> Stick:
    """Stick deflection that asks q to move along a world direction."""
    th = float(obs.pose[2])
    c, s = math.cos(th), math.sin(th)
    f = gain * (c * direction[0] + s * direction[1])
    left = gain * (-s * direction[0] + c * direction[1])
    return (min(max(f, -1.0), 1.0), min(max(left, -1.0), 1.0))


class User(Protocol):
    """A simulated joystick user."""

    def reset(self, rng: np.random.Generator) -> None:
        """Start an episode with a fresh generator."""
        ...

    def command(self, obs: Observation) -> Stick | None:
        """The stick for this tick, or None at rest."""
        ...


@dataclass
class Autonomous:
    """Nobody touches the stick."""

    def reset(self, rng: np.random.Generator) -> None:
        """Nothing to reset."""

    def command(self, obs: Observation) -> Stick | None:
        """Always at rest."""
        return None


@dataclass
class Scripted:
    """A timeline of stick deflections.

    Attributes:
        timeline: Entries (t_start [s], t_end [s], forward, left); at rest outside them.
    """

    timeline: Sequence[tuple[float, float, float, float]] = ()

    def reset(self, rng: np.random.Generator) -> None:
        """Nothing to reset."""

    def command(self, obs: Observation) -> Stick | None:
        """The entry covering the current time, if any."""
        for t0, t1, f, left in self.timeline:
            if t0 <= obs.time < t1:
                return (f, left)
        return None


@dataclass
class GoalDirected:
    """A user with a target of their own (a subtask off the plan), who lets go once there.

    Attributes:
        target: The user's own target (x, y) [m].
        start: When the user takes over [s].
        stop: When the user gives up at the latest [s].
        let_go_radius: Distance to the target at which the user lets go [m].
        gain: Stick deflection (1 = full).
    """

    target: tuple[float, float]
    start: float = 0.0
    stop: float = math.inf
    let_go_radius: float = 0.4
    gain: float = 1.0
    _done: bool = field(default=False, init=False, repr=False)

    def reset(self, rng: np.random.Generator) -> None:
        """Forget that the target was reached."""
        self._done = False

    def command(self, obs: Observation) -> Stick | None:
        """Drive at the target while it is far and the time window is open."""
        if self._done or not self.start <= obs.time < self.stop:
            return None
        d = np.asarray(self.target, dtype=float) - obs.q
        n = float(np.hypot(*d))
        if n < self.let_go_radius:
            self._done = True
            return None
        return _toward(obs, d / n, self.gain)


@dataclass
class Consistent:
    """A user whose input agrees with the plan (Fig. 8 right, part b), turned by a small angle.

    Attributes:
        start: When the user starts [s].
        stop: When the user stops [s].
        angle: Angle between the user's direction and the plan's [rad] (below π/2 to agree).
        gain: Stick deflection.
    """

    start: float = 0.0
    stop: float = math.inf
    angle: float = math.radians(25.0)
    gain: float = 0.8

    def reset(self, rng: np.random.Generator) -> None:
        """Nothing to reset."""

    def command(self, obs: Observation) -> Stick | None:
        """Push along the plan, turned by ``angle``."""
        if obs.plan_direction is None or not self.start <= obs.time < self.stop:
            return None
        c, s = math.cos(self.angle), math.sin(self.angle)
        p = obs.plan_direction
        return _toward(obs, np.array([c * p[0] - s * p[1], s * p[0] + c * p[1]]), self.gain)


@dataclass
class Careless:
    """A user who drives straight at things: full deflection at a point, or straight ahead.

    Attributes:
        target: Point to drive at (x, y) [m]; None drives straight ahead.
        start: When the user starts [s].
        stop: When the user stops [s].
    """

    target: tuple[float, float] | None = None
    start: float = 0.0
    stop: float = math.inf

    def reset(self, rng: np.random.Generator) -> None:
        """Nothing to reset."""

    def command(self, obs: Observation) -> Stick | None:
        """Full stick at the target (or forward)."""
        if not self.start <= obs.time < self.stop:
            return None
        if self.target is None:
            return (1.0, 0.0)
        d = np.asarray(self.target, dtype=float) - obs.q
        n = float(np.hypot(*d))
        if n == 0.0:
            return (1.0, 0.0)
        f, left = _toward(obs, d / n, 1.0)
        full = max(abs(f), abs(left))
        return (f / full, left / full)


@dataclass
class Noisy:
    """Gaussian noise on another user's stick (only while that user pushes it).

    Attributes:
        base: The user whose stick is noisy.
        std: Standard deviation per axis (stick units).
    """

    base: User
    std: float = 0.15
    _rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0), repr=False)

    def reset(self, rng: np.random.Generator) -> None:
        """Seed this wrapper and the wrapped user."""
        self._rng = rng
        self.base.reset(rng)

    def command(self, obs: Observation) -> Stick | None:
        """The base stick plus noise, clipped to the square."""
        j = self.base.command(obs)
        if j is None:
            return None
        n = self._rng.normal(0.0, self.std, 2)
        return (float(np.clip(j[0] + n[0], -1, 1)), float(np.clip(j[1] + n[1], -1, 1)))


@dataclass
class Tremor:
    """A periodic tremor on another user's stick (4–6 Hz is typical of essential tremor).

    Attributes:
        base: The user with the tremor.
        amplitude: Tremor amplitude (stick units).
        frequency: Tremor frequency [Hz].
    """

    base: User
    amplitude: float = 0.3
    frequency: float = 5.0
    _phase: NDArray[np.float64] = field(default_factory=lambda: np.zeros(2), repr=False)

    def reset(self, rng: np.random.Generator) -> None:
        """Draw the tremor's phases and seed the wrapped user."""
        self._phase = rng.uniform(0.0, 2.0 * math.pi, 2)
        self.base.reset(rng)

    def command(self, obs: Observation) -> Stick | None:
        """The base stick plus the tremor, clipped to the square."""
        j = self.base.command(obs)
        if j is None:
            return None
        w = 2.0 * math.pi * self.frequency * obs.time
        f = j[0] + self.amplitude * math.sin(w + self._phase[0])
        left = j[1] + self.amplitude * math.sin(w + self._phase[1])
        return (float(np.clip(f, -1, 1)), float(np.clip(left, -1, 1)))


@dataclass
class Wandering:
    """A user who pushes the stick in a new random direction now and then (soaks, fuzzing).

    Attributes:
        spread: Directions are drawn uniformly within ±``spread``·π [rad] of straight ahead.
        hold: Shortest and longest time a direction is held [s].
    """

    spread: float = 0.6
    hold: tuple[float, float] = (0.3, 2.0)
    _rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0), repr=False)
    _stick: Stick = (1.0, 0.0)
    _next: float = 0.0

    def reset(self, rng: np.random.Generator) -> None:
        """Start again with the episode's generator."""
        self._rng, self._stick, self._next = rng, (1.0, 0.0), 0.0

    def command(self, obs: Observation) -> Stick:
        """The stick: full deflection in the current direction, a new one when it is time."""
        if obs.time >= self._next:
            a = self.spread * self._rng.uniform(-math.pi, math.pi)
            self._stick = (math.cos(a), math.sin(a))
            self._next = obs.time + self._rng.uniform(*self.hold)
        return self._stick
