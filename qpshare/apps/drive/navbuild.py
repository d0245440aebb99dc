"""Building a navigation function for a clicked goal in a background thread.

The window keeps drawing and the chair keeps obeying the stick while φ is built: the build runs
in a daemon thread, and the session polls :meth:`NavBuild.poll` every frame.  The first build in
a fresh process also compiles the planner's kernels, which takes seconds; the progress shown is
the stage and the time spent, as the planner reports no fraction done.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import numpy as np

from qpshare.errors import GoalError
from qpshare.planning.grid import OccupancyGrid
from qpshare.planning.navigation import NavigationFunction

__all__ = ["NavBuild", "NavSettings", "build_navigation"]


@dataclass(frozen=True)
class NavSettings:
    """How φ is built for a goal (the scenario's settings).

    Attributes:
        robot_radius: Radius by which obstacles are grown [m].
        clearance_weight: Clearance cost of φ.
        clearance_distance: Reach of the clearance cost [m].
    """

    robot_radius: float = 0.35
    clearance_weight: float = 0.0
    clearance_distance: float = 1.0


def build_navigation(
    grid: OccupancyGrid,
    goal: tuple[float, float],
    settings: NavSettings,
    start: tuple[float, float] | None,
) -> NavigationFunction:
    """φ to ``goal``, checked to be reachable from ``start``.

    Raises:
        GoalError: The goal is outside the map, in a grown obstacle, or not reachable from start.
    """
    return NavigationFunction(
        grid,
        goal,
        robot_radius=settings.robot_radius,
        clearance_weight=settings.clearance_weight,
        clearance_distance=settings.clearance_distance,
        start=None if start is None else np.asarray(start, dtype=float),
    )


@dataclass
class NavBuild:
    """One build of φ in a background thread.

    Attributes:
        goal: The clicked goal (x, y) [m].
        clicked: Simulated time of the click [s].
        started: Wall-clock start (``time.perf_counter``) [s].
    """

    goal: tuple[float, float]
    clicked: float
    started: float = field(default_factory=time.perf_counter)

    def __post_init__(self) -> None:
        self._result: NavigationFunction | None = None
        self._error: str | None = None
        self._done = threading.Event()
        self._thread: threading.Thread | None = None

    def start(
        self, grid: OccupancyGrid, settings: NavSettings, start: tuple[float, float] | None
    ) -> NavBuild:
        """Start the build in a daemon thread; returns self."""

        def work() -> None:
            try:
                self._result = build_navigation(grid, self.goal, settings, start)
            except (GoalError, ValueError) as exc:
                self._error = str(exc)
            finally:
                self._done.set()

        self._thread = threading.Thread(target=work, name="qpshare-navfn", daemon=True)
        self._thread.start()
        return self

    def run(
        self, grid: OccupancyGrid, settings: NavSettings, start: tuple[float, float] | None
    ) -> NavBuild:
        """Build in this thread (headless replay: the goal takes effect at the click's tick)."""
        try:
            self._result = build_navigation(grid, self.goal, settings, start)
        except (GoalError, ValueError) as exc:
            self._error = str(exc)
        self._done.set()
        return self

    @property
    def done(self) -> bool:
        """Whether the build has finished (well or not)."""
        return self._done.is_set()

    def wait(self, timeout: float | None = None) -> bool:
        """Block until done or ``timeout`` [s]; whether it is done."""
        return self._done.wait(timeout)

    @property
    def result(self) -> NavigationFunction | None:
        """φ once built, else None."""
        return self._result if self.done else None

    @property
    def error(self) -> str | None:
        """Why the goal was refused, once done, else None."""
        return self._error if self.done else None

    def progress(self) -> str:
        """A line for the window: the stage and the wall time spent so far."""
        spent = time.perf_counter() - self.started
        spinner = "|/-\\"[int(spent * 8) % 4]
        return f"{spinner} building φ to ({self.goal[0]:.2f}, {self.goal[1]:.2f}) m: {spent:4.1f} s"
