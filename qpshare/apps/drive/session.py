"""The drive session: the person's events applied to the simulator, one tick at a time.

The session knows no pygame and no wall clock.  It holds a
:class:`~qpshare.sim.simulator.Simulator` whose user is the stick (:class:`StickUser`), applies
events at the simulated time they arrive, runs ticks through the simulator's own phases
(``decide``, ``move``, ``check_end``) so its log, CSV and metrics are the ones ``qpshare run``
writes, and records every event with the simulated time it took effect, which is what makes a
recorded session replay exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from qpshare.control.coordinators import Coordinator
from qpshare.control.coordinators_passthrough import PassThroughCoordinator
from qpshare.control.tick import Decision
from qpshare.errors import QPShareError
from qpshare.planning.navigation import NavigationFunction
from qpshare.sim.scenarios import COORDINATORS, Scenario, make_coordinator
from qpshare.sim.simulator import Episode, Simulator
from qpshare.sim.users import Observation

from .events import STICK_KEYS, Event, StickState
from .navbuild import NavBuild, NavSettings

__all__ = ["NEXT_COORDINATOR_KEY", "DriveSession", "StickUser", "coordinator_names"]

NEXT_COORDINATOR_KEY = "c"
"""Key that switches to the next coordinator; the digit keys 1–9 pick one by its place."""

NONE = "none"
"""Name of driving without a coordinator (the stick straight to the chair)."""


@dataclass
class StickUser:
    """The user of a drive: whatever the stick is set to (None at rest)."""

    stick: tuple[float, float] = (0.0, 0.0)

    def reset(self, rng: np.random.Generator) -> None:
        """Let go of the stick."""
        self.stick = (0.0, 0.0)

    def command(self, obs: Observation) -> tuple[float, float] | None:
        """The stick now, or None when it is centred."""
        return None if self.stick == (0.0, 0.0) else self.stick


def _goal_entry(goal: tuple[float, float], t: float) -> dict[str, Any]:
    return {"goal": [float(goal[0]), float(goal[1])], "set": t, "reached": None, "ended": None}


def coordinator_names(scenario: Scenario) -> list[str]:
    """The coordinators a drive can switch between: the scenario's own first, then the rest."""
    names = [*COORDINATORS, NONE]
    own = next((k for k, v in COORDINATORS.items() if v == scenario.coordinator_spec), "scenario")
    if own == "scenario":
        names.insert(0, own)
    else:
        names.remove(own)
        names.insert(0, own)
    return names


class DriveSession:
    """A person driving a scenario's chair.

    Args:
        scenario: The scenario (map, obstacles, start, chair, sensors, tick; its goal, if any,
            is the first goal; its user model is replaced by the stick).
        coordinator: Coordinator to start with (a name of
            :data:`~qpshare.sim.scenarios.COORDINATORS` or ``"none"``); the scenario's own by
            default.
        background: Build the navigation function of a clicked goal in a background thread
            (live); False builds it at once, so the goal takes effect at the click's tick
            (replay).
        seed: Seed of the sensor noise; the scenario's by default.

    Raises:
        QPShareError: The coordinator name is unknown.
    """

    def __init__(
        self,
        scenario: Scenario,
        coordinator: str | None = None,
        *,
        background: bool = False,
        seed: int | None = None,
    ) -> None:
        self.scenario = scenario
        self.names = coordinator_names(scenario)
        name = self.names[0] if coordinator is None else coordinator
        if name not in self.names:
            raise QPShareError(f"unknown coordinator '{name}'; choose one of {self.names}")
        self.background = background
        self.user = StickUser()
        self.sim: Simulator = scenario.simulator()
        self.sim.user = self.user
        self.sim.duration = math.inf
        self.sim.stall_time = None  # a person may stop and think; only they end a session
        self.sim.stop_on_collision = False
        self.settings = NavSettings(
            scenario.chair.radius, scenario.clearance_weight, scenario.clearance_distance
        )
        self.seed = scenario.seed if seed is None else seed
        self.sim.reset(self.seed)
        self.coordinator_name = ""
        self.switches: list[dict[str, Any]] = []
        self.set_coordinator(name)
        self.stick = StickState()
        self.events: list[Event] = []
        self.pending: NavBuild | None = None
        self.goals: list[dict[str, Any]] = []
        self.message = ""
        self.quit = False
        self.decision: Decision | None = None
        """The coordinator's decision of the last tick."""
        self.clearance = math.inf
        """Clearance of the chair now [m] (capped at 1.5 m)."""
        self.collisions = 0
        """Collisions so far (ticks that start one)."""
        self.trail: list[tuple[float, float]] = [(float(self.sim.q[0]), float(self.sim.q[1]))]
        """q after every tick [m]."""
        if scenario.goal is not None:
            self.goals.append(_goal_entry(scenario.goal, 0.0))

    # ------------------------------------------------------------------ state

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return float(self.sim.time)

    @property
    def nav(self) -> NavigationFunction | None:
        """φ of the current goal, or None."""
        return self.sim.nav

    def set_coordinator(self, name: str) -> None:
        """Switch the coordinator (it takes effect at the next tick)."""
        chair = self.scenario.chair
        coordinator: Coordinator
        if name == NONE:
            coordinator = PassThroughCoordinator(chair, follow_plan=False)
        elif name == "scenario":
            coordinator = make_coordinator(self.scenario.coordinator_spec, chair)
        else:
            coordinator = make_coordinator(COORDINATORS[name], chair)
        self.sim.coordinator = coordinator
        self.coordinator_name = name
        self.switches.append({"t": self.time, "coordinator": name})
        self.message = f"coordinator: {name}"

    # ------------------------------------------------------------------ events

    def handle(self, event: Event) -> None:
        """Apply one event now.

        Every event but a click is recorded at once; a click when its goal takes effect (see
        :meth:`poll`).
        """
        if event.kind != "click":
            self.events.append(Event(self.time, event.kind, event.key, stick=event.stick))
        if event.kind in ("press", "release", "stick"):
            self.stick.apply(event)
            if event.kind == "press":
                self._press(event.key)
        elif event.kind == "click":
            self._click(event.point)
        elif event.kind == "clear":
            self.pending = None
            if self.sim.nav is not None:
                self.goals[-1]["ended"] = self.time
            self.sim.nav = None
            self.message = "goal cleared"
        elif event.kind == "quit":
            self.quit = True

    def _press(self, key: str) -> None:
        if key in STICK_KEYS:
            return
        if key == NEXT_COORDINATOR_KEY:
            i = self.names.index(self.coordinator_name)
            self.set_coordinator(self.names[(i + 1) % len(self.names)])
        elif key.isdigit() and 1 <= int(key) <= len(self.names):
            self.set_coordinator(self.names[int(key) - 1])

    def _click(self, point: tuple[float, float]) -> None:
        q = self.sim.q
        build = NavBuild((float(point[0]), float(point[1])), self.time)
        start = (float(q[0]), float(q[1]))
        grid = self.scenario.grid
        self.pending = (
            build.start(grid, self.settings, start)
            if self.background
            else build.run(grid, self.settings, start)
        )
        self.poll()

    def poll(self) -> None:
        """Take a finished build of φ: the goal takes effect now (and is recorded now)."""
        build = self.pending
        if build is None or not build.done:
            return
        self.pending = None
        if build.result is None:
            self.message = f"goal refused: {build.error}"
            return
        if self.sim.nav is not None:
            self.goals[-1]["ended"] = self.time
        self.sim.nav = build.result
        self.events.append(Event(self.time, "click", point=build.goal, clicked=build.clicked))
        self.goals.append(_goal_entry(build.goal, self.time))
        self.message = f"goal ({build.goal[0]:.2f}, {build.goal[1]:.2f}) set"

    # ------------------------------------------------------------------ ticks

    def tick(self) -> Decision:
        """One tick of the simulator with the stick as it is now.

        Reaching the goal does not end a drive: the arrival is noted and the goal cleared.
        """
        self.poll()
        self.user.stick = self.stick.value()
        decision = self.sim.decide()
        self.sim.move()
        self.sim.check_end()
        was = self.clearance < 0.0
        sim = self.sim
        self.clearance = sim.world.clearance(sim.q, sim.chair.radius, sim.time, max_distance=1.5)
        self.collisions += int(self.clearance < 0.0 and not was)
        self.trail.append((float(sim.q[0]), float(sim.q[1])))
        if self.sim.done and self.sim.reason == "goal":
            self.goals[-1]["reached"] = self.goals[-1]["ended"] = self.time
            self.message = f"goal reached after {self.time - self.goals[-1]['set']:.1f} s"
            self.sim.nav = None
            self.sim.done, self.sim.reason = False, ""
        self.decision = decision
        return decision

    def episode(self) -> Episode:
        """The log and the ``qpshare run`` metrics of the drive so far, with the drive's own.

        The extra metrics are ``goals`` (each goal: when it was set, reached, and ended by
        arrival, a right click or a new goal [s], None for not yet), ``coordinators`` (each
        switch) and ``reached`` (whether the last goal was reached).
        """
        self.sim.reason = "quit" if self.quit else "timeout"
        episode = self.sim.episode()
        self.sim.reason = ""
        episode.metrics["goals"] = [dict(g) for g in self.goals]
        episode.metrics["coordinators"] = [dict(s) for s in self.switches]
        episode.metrics["reached"] = bool(self.goals) and self.goals[-1]["reached"] is not None
        return episode
