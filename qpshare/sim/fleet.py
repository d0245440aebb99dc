"""Several chairs and walking companions in one world, stepped in lockstep.

Each chair is a :class:`~qpshare.sim.simulator.Simulator` with its own user, coordinator and goal.
Its world is the shared one plus the discs of the other chairs, so its laser and IR sensors see them
as they see any obstacle.  Its tracker (``Simulator.agents``) knows every companion and every other
chair by name, with position, velocity and heading, as a real fleet would know them from a people
tracker and from the other chairs' odometry over a radio link; the behaviours
(:mod:`qpshare.control.behaviours`) read them from there.

A tick runs in three phases, each for all chairs before the next: every chair senses and
decides where all of them are at time t, every chair moves, then the new positions are recorded
and every chair checks whether its episode has ended.  A chair whose episode has ended stays
where it is, an obstacle to the others, until all have ended.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from qpshare.control.chair import ChairParams, ChairState
from qpshare.control.coordinators import Coordinator
from qpshare.control.memory import ReturnMemory
from qpshare.control.tick import Agent
from qpshare.control.tracking import MotionTracker
from qpshare.planning.navigation import NavigationFunction
from qpshare.planning.replan import Replanner
from qpshare.sim.simulator import Episode, Simulator
from qpshare.sim.users import Autonomous, User
from qpshare.sim.world import Circle, Tracked, World

__all__ = ["ChairSpec", "Companion", "Fleet", "FleetEpisode"]


@dataclass(frozen=True)
class Companion:
    """A person walking with the chairs: an obstacle to their sensors, an agent to their trackers.

    Attributes:
        name: The name behaviours refer to it by.
        body: Its shape and motion (a :class:`~qpshare.sim.world.Circle` with a motion).
    """

    name: str
    body: Circle

    def agent(self, t: float) -> Agent:
        """Its tracked state at time t."""
        return Agent(self.name, self.body.center_at(t), self.body.motion.velocity(t))


@dataclass
class ChairSpec:
    """One chair of a fleet.

    Attributes:
        name: The name the other chairs' behaviours refer to it by.
        start: Start pose of the axle (x [m], y [m], θ [rad]).
        coordinator: Its input coordinator.
        user: Its joystick user.
        nav: Navigation function to its goal, or None.
        chair: Its parameters.
        memory: Its memory of returns (see :class:`~qpshare.sim.simulator.Simulator`).
        planner: Its mapping layer and replanned navigation function (to ``nav``'s goal), or
            None for the static plan ``nav``.
        tracker: Its tracker of moving returns; ``"auto"`` gives a chair with a planner one of
            its own, as :meth:`~qpshare.sim.scenarios.Scenario.simulator` wires a single chair
            (the other chairs and the companions are what the mapping layer leaves for it to
            follow), and none to a chair without; None: no tracker.
    """

    name: str
    start: tuple[float, float, float]
    coordinator: Coordinator
    user: User = field(default_factory=Autonomous)
    nav: NavigationFunction | None = None
    chair: ChairParams = field(default_factory=ChairParams)
    memory: ReturnMemory | None = field(default_factory=ReturnMemory)
    planner: Replanner | None = None
    tracker: MotionTracker | Literal["auto"] | None = "auto"

    def motion_tracker(self) -> MotionTracker | None:
        """The tracker this chair's simulator gets (see ``tracker``)."""
        if self.tracker == "auto":
            return None if self.planner is None else MotionTracker(decel=self.chair.a_max)
        return self.tracker


@dataclass
class FleetEpisode:
    """The outcome of a fleet run.

    Attributes:
        episodes: Per chair, its log and metrics.
        companions: Per companion, its position (n, 2) at every tick time [m].
        times: The tick times (n,) [s].
        metrics: Fleet figures: ``min_separation`` (smallest gap between two chairs' discs [m])
            and ``chair_collisions`` (ticks in which two discs overlap).
        seed: The seed.
    """

    episodes: dict[str, Episode]
    companions: dict[str, NDArray[np.float64]]
    times: NDArray[np.float64]
    metrics: dict[str, Any]
    seed: int | None = None

    def column(self, name: str, column: str) -> NDArray[np.float64]:
        """A column of a chair's log at every tick time (n,), held once its episode ended."""
        values = self.episodes[name].log[column]
        out = np.full(len(self.times), values[-1] if len(values) else np.nan)
        k = min(len(values), len(out))
        out[:k] = values[:k]
        return out

    def q(self, name: str) -> NDArray[np.float64]:
        """Path of a chair's q at every tick time (n, 2), held at its last point once it ended."""
        return np.stack([self.column(name, "qx"), self.column(name, "qy")], axis=1)


class Fleet:
    """Several chairs and companions in one world.

    Args:
        world: The shared true world (static map and unmodelled obstacles, companions not
            included).
        chairs: The chairs (unique names).
        companions: The companions (unique names, distinct from the chairs').
        dt: Tick [s].
        duration: Time limit [s].
        stall_time: Per chair, see :class:`~qpshare.sim.simulator.Simulator`.
        stop_on_collision: Per chair, see :class:`~qpshare.sim.simulator.Simulator`.
        simulator_options: Further keyword arguments for every chair's simulator (laser, ir,
            goal_tolerance, goal_speed, ...).

    Raises:
        ValueError: Names repeat, there is no chair, or two chairs share a memory or a tracker.
    """

    def __init__(
        self,
        world: World,
        chairs: Sequence[ChairSpec],
        companions: Sequence[Companion] = (),
        dt: float = 0.05,
        duration: float = 60.0,
        stall_time: float | None = None,
        stop_on_collision: bool = True,
        **simulator_options: Any,
    ) -> None:
        names = [c.name for c in chairs] + [c.name for c in companions]
        if not chairs:
            raise ValueError("Fleet: at least one chair")
        if len(set(names)) != len(names):
            raise ValueError(f"Fleet: names must be unique, got {names}")
        memories = [id(c.memory) for c in chairs if c.memory is not None]
        if len(set(memories)) != len(memories):
            raise ValueError("Fleet: every chair needs a memory of its own")
        trackers = [spec.motion_tracker() for spec in chairs]
        tracked = [id(t) for t in trackers if t is not None]
        if len(set(tracked)) != len(tracked):
            raise ValueError("Fleet: every chair needs a tracker of its own")
        self.world = world
        self.chairs = tuple(chairs)
        self.companions = tuple(companions)
        self.dt = dt
        self._tracks: list[Tracked] = []
        bodies: list[Circle] = []
        for spec in self.chairs:
            start = ChairState(*spec.start).q(spec.chair.d)
            track = Tracked(start)
            self._tracks.append(track)
            bodies.append(Circle((float(start[0]), float(start[1])), spec.chair.radius, track))
        shared = [*world.obstacles, *(c.body for c in self.companions)]
        self.sims: list[Simulator] = []
        self._worlds: list[World] = []
        for i, spec in enumerate(self.chairs):
            view = World(world.grid, [*shared, *(b for j, b in enumerate(bodies) if j != i)])
            self._worlds.append(view)
            self.sims.append(
                Simulator(
                    view,
                    spec.coordinator,
                    spec.start,
                    spec.nav,
                    spec.user,
                    spec.chair,
                    dt=dt,
                    duration=duration,
                    stall_time=stall_time,
                    stop_on_collision=stop_on_collision,
                    agents=self._tracker(i),
                    memory=spec.memory,
                    planner=spec.planner,
                    tracker=trackers[i],
                    **simulator_options,
                )
            )
        self.seed: int | None = None
        self.time = 0.0

    @property
    def goals(self) -> dict[str, tuple[float, float]]:
        """The goal of every chair that has one, by name."""
        return {spec.name: spec.nav.goal for spec in self.chairs if spec.nav is not None}

    def _tracker(self, i: int) -> Callable[[float], list[Agent]]:
        def agents(t: float) -> list[Agent]:
            out = [c.agent(t) for c in self.companions]
            for j, sim in enumerate(self.sims):
                if j != i:
                    st = sim.state
                    moving = not sim.done
                    velocity = sim.velocity if moving else np.zeros(2)
                    omega = st.nu[1] if moving else 0.0
                    out.append(Agent(self.chairs[j].name, sim.q, velocity, st.theta, omega))
            return out

        return agents

    def _record(self) -> None:
        for track, sim in zip(self._tracks, self.sims, strict=True):
            track.record(self.time, sim.q, np.zeros(2) if sim.done else sim.velocity)
        for view in self._worlds:
            view.invalidate()

    def reset(self, seed: int | None = None) -> None:
        """Start an episode: every chair at its start, each with its own seed drawn from seed.

        Args:
            seed: Seed of the whole fleet run.
        """
        self.seed = seed
        children = np.random.SeedSequence(seed).spawn(len(self.sims))
        self.time = 0.0
        for track in self._tracks:
            track.clear()  # back at its start: where each chair's disc stands at t = 0
        for view in self._worlds:
            view.invalidate()
        for sim, child in zip(self.sims, children, strict=True):
            sim.reset(int(child.generate_state(1)[0]))
        self._separations: list[float] = []

    @property
    def done(self) -> bool:
        """Whether every chair's episode has ended."""
        return all(sim.done for sim in self.sims)

    def step(self) -> None:
        """One tick of every chair whose episode has not ended."""
        running = [sim for sim in self.sims if not sim.done]
        for sim in running:
            sim.decide()
        for sim in running:
            sim.move()
        self.time = running[0].time
        self._record()
        for sim in running:
            sim.check_end()
        self._separations.append(self.min_separation())

    def min_separation(self) -> float:
        """Smallest gap between the discs of two chairs now [m] (inf for one chair)."""
        best = np.inf
        for i in range(len(self.sims)):
            for j in range(i + 1, len(self.sims)):
                gap = float(np.hypot(*(self.sims[i].q - self.sims[j].q)))
                gap -= self.chairs[i].chair.radius + self.chairs[j].chair.radius
                best = min(best, gap)
        return float(best)

    def run(self, seed: int | None = None) -> FleetEpisode:
        """Reset and run until every chair's episode has ended.

        Args:
            seed: Seed of the run.

        Returns:
            The episode of every chair and the fleet figures.
        """
        self.reset(seed)
        while not self.done:
            self.step()
        return self.episode()

    def episode(self) -> FleetEpisode:
        """The run so far."""
        n = len(self._separations)
        times = np.arange(n, dtype=float) * self.dt
        companions = {
            c.name: np.array([c.body.center_at(t) for t in times]).reshape(-1, 2)
            for c in self.companions
        }
        seps = np.asarray(self._separations)
        metrics = {
            "min_separation": float(seps.min()) if n else float("inf"),
            "chair_collisions": int(np.sum(seps < 0.0)),
        }
        episodes = {
            spec.name: sim.episode() for spec, sim in zip(self.chairs, self.sims, strict=True)
        }
        return FleetEpisode(episodes, companions, times, metrics, self.seed)
