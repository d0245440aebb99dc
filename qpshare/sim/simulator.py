"""The simulator: a chair with laser and IR in the true world, a user, a planner, a coordinator.

One tick (DESIGN §3): sense the true world, ask the user, build the
:class:`~qpshare.control.tick.Tick` from the scans and ∇φ of the nominal map, let the coordinator
decide, let the motor controller apply the chair's limits, integrate the unicycle exactly over the
tick, and log.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from qpshare.control.builder import build_tick
from qpshare.control.chair import ChairParams, ChairState, J, apply_limits, integrate
from qpshare.control.constraints import GoalConstraint, ObstacleConstraint
from qpshare.control.coordinators import Coordinator
from qpshare.control.memory import ReturnMemory
from qpshare.control.scan import Scan
from qpshare.control.sensing import DEFAULT_POLICY, SensorPolicy
from qpshare.control.tick import Agent, Decision, Mode, Tick
from qpshare.control.tracking import MotionTracker
from qpshare.planning.navigation import NavigationFunction
from qpshare.planning.replan import Replanner
from qpshare.sim.contact import at_fault, contact_normal
from qpshare.sim.episode import LOG_COLUMNS, MODES, TIMING_COLUMNS, Episode
from qpshare.sim.people import Body, Crowd
from qpshare.sim.sensors import IRSensors, Laser
from qpshare.sim.users import Autonomous, Observation, User
from qpshare.sim.world import World

__all__ = ["DEFAULT_STALL_TIME", "LOG_COLUMNS", "MODES", "TIMING_COLUMNS", "Episode", "Simulator"]

DEFAULT_STALL_TIME = 10.0
"""The stall rule of the scenarios and the study: no 5 cm of progress in this long [s]."""
_OPEN_SPACE = SensorPolicy(blank_range=math.inf)
"""The sensor checks where the static map puts nothing within the laser's range."""
_NO_GOAL = (Mode.IDLE, Mode.MANUAL)


def _descent_direction(gradient: NDArray[np.float64] | None) -> NDArray[np.float64] | None:
    """Unit vector of −∇φ, or None without a usable gradient."""
    if gradient is None:
        return None
    n = float(np.hypot(gradient[0], gradient[1]))
    if n == 0.0 or not math.isfinite(n):
        return None
    out: NDArray[np.float64] = -gradient / n
    return out


@dataclass
class Simulator:
    """A simulated chair in a true world, driven by a user through a coordinator.

    Attributes:
        world: The true world (static map plus unmodelled obstacles).
        coordinator: Turns each tick into a command.
        start: Start pose of the axle (x [m], y [m], θ [rad]).
        nav: Navigation function of the nominal map to the goal, or None (no goal).
        user: The joystick user.
        chair: The chair.
        laser: Front laser.
        ir: Rear IR sensors.
        dt: Tick [s].
        duration: Time limit [s].
        goal_tolerance: Distance of q to the goal that counts as arrival [m].
        goal_speed: Planner speed [m/s]; ``chair.v_max`` by default.
        slow_radius: The planner slows down linearly within this φ of the goal [m].
        stop_on_collision: End the episode at the first collision.
        last_scan: The laser scan of the last tick (after a step; for inspection and animation).
        last_tick: The tick the coordinator saw last.
        last_decision: The coordinator's last decision.
        memory: Short memory of returns (closes the laser's blind spot beside the chair); None
            uses the current scans only.
        stall_time: End the episode ("stalled") when q has moved less than 5 cm in this many
            seconds; None never does.
        agents: What the chair's tracker knows of other agents (companions, other chairs) at a
            time, for the behaviours; None tracks nothing.
        people: People moved by the social force (their bodies must be obstacles of the
            world); the simulator resets them and moves them after each tick, the chair among
            the bodies they avoid.  None: no such people.
        planner: The mapping layer and replanned navigation function; when given, the memory
            keeps only the returns the static map does not explain, the static and layer
            squares near the chair join them, and ``nav`` supplies only the goal and the metrics.
        tracker: Estimates how the current returns move; the predicted points of those that
            approach the chair join the tick's obstacles (scenarios wire one with the mapping
            layer).  None treats every return as still.
    """

    world: World
    coordinator: Coordinator
    start: tuple[float, float, float]
    nav: NavigationFunction | None = None
    user: User = field(default_factory=Autonomous)
    chair: ChairParams = field(default_factory=ChairParams)
    laser: Laser = field(default_factory=Laser)
    ir: IRSensors = field(default_factory=IRSensors)
    dt: float = 0.05
    duration: float = 60.0
    goal_tolerance: float = 0.25
    goal_speed: float | None = None
    slow_radius: float = 1.0
    stop_on_collision: bool = True
    memory: ReturnMemory | None = field(default_factory=ReturnMemory)
    stall_time: float | None = None
    agents: Callable[[float], Sequence[Agent]] | None = None
    people: Crowd | None = None
    planner: Replanner | None = None
    tracker: MotionTracker | None = None

    def __post_init__(self) -> None:
        self.last_scan: Scan | None = None
        self.last_tick: Tick | None = None
        self.last_decision: Decision | None = None
        if not (math.isfinite(self.dt) and self.dt > 0.0):
            raise ValueError(f"dt: expected a positive number of seconds, got {self.dt}")
        self._delta = float(getattr(self.coordinator, "delta", 0.5))
        self._phi_limit = float(getattr(self.coordinator, "phi_limit", 2.0 * math.pi / 3.0))
        self._obstacle_rows = ObstacleConstraint(self.chair, self._delta)
        self._goal_rows = GoalConstraint(self._phi_limit)
        self._static_world: World | None = None  # built the first time a laser sees nothing
        self.reset(seed=None)

    # ------------------------------------------------------------------ state

    def reset(self, seed: int | None = None) -> Observation:
        """Start an episode: the chair at rest at the start, fresh generators from the seed.

        Args:
            seed: Seed of every random draw of the episode (sensor noise, user).

        Returns:
            The first observation.
        """
        self.seed = seed
        root = np.random.default_rng(seed)
        self._rng_sensors, rng_user = root.spawn(2)
        self.user.reset(rng_user)
        if self.people is not None:
            self.people.reset(root.spawn(1)[0])  # a third stream: the first two stay as they were
        x, y, th = (float(v) for v in self.start)
        self.state = ChairState(x, y, th)
        self.time = 0.0
        self._ticks = 0
        self._rows: list[list[float]] = []
        self._in_collision = False
        self._collisions = 0
        self._at_fault = 0
        self._anchor = (0.0, self.q)
        self._nu_next: NDArray[np.float64] | None = None
        self._clearance = self.world.clearance(self.q, self.chair.radius, 0.0, max_distance=1.5)
        if self.memory is not None:
            self.memory.clear()
        if self.tracker is not None:
            self.tracker.clear()
        reset = getattr(self.coordinator, "reset", None)
        if callable(reset):
            reset()  # a backend benched in the last episode gets another chance
        if self.planner is not None:
            self.planner.reset()
        self.done = False
        self.reason = ""
        return self.observation()

    @property
    def q(self) -> NDArray[np.float64]:
        """The controlled point now [m]."""
        return self.state.q(self.chair.d)

    def observation(self) -> Observation:
        """What the user knows now."""
        q = self.q
        gradient = None if self.nav is None else self.nav.gradient(q)
        return Observation(self.time, self.state.pose, q, _descent_direction(gradient))

    # ------------------------------------------------------------------ one tick

    def step(self) -> Decision:
        """Run one tick and log it.

        Returns:
            The coordinator's decision of this tick.

        Raises:
            RuntimeError: The episode has already ended.
        """
        decision = self.decide()
        self.move()
        self.check_end()
        return decision

    def decide(self) -> Decision:
        """First phase of a tick: sense, ask the user and the coordinator, log.

        :meth:`step` runs the three phases in turn; :class:`~qpshare.sim.fleet.Fleet` runs each
        phase for all its chairs before the next, so that every chair senses the others where
        they are at the same instant.

        Returns:
            The coordinator's decision.

        Raises:
            RuntimeError: The episode has already ended.
        """
        if self.done:
            raise RuntimeError("the episode has ended; call reset()")
        t0 = time.perf_counter()
        pose = self.state.pose
        laser = self.laser.scan(self.world, pose, self.time, self._rng_sensors)
        ir = self.ir.scan(self.world, pose, self.time, self._rng_sensors)
        q = self.q
        if self.planner is not None:  # the memory keeps only what the static map does not explain
            self.planner.update((laser, ir), q, self.time)
            returns = self.planner.costmap.returns
        else:
            returns = np.vstack([laser.obstacle_points(), ir.obstacle_points()])
        ahead = (
            None
            if self.tracker is None
            else self.tracker.update(
                returns, q, self.time, self.chair.radius, scan=laser, velocity=self.velocity
            )
        )
        if self.planner is not None and self.tracker is not None:  # people are not walls
            speed = np.hypot(*self.tracker.velocities.T)
            self.planner.note_moving(
                self.tracker.points[speed >= self.tracker.min_speed], self.time
            )
        if self.memory is not None:  # with a layer, only the returns it bears out are kept
            keep = None if self.planner is None else self.planner.costmap.bears_out(returns)
            returns = self.memory.update(returns, q, self.time, laser, keep)
        if self.planner is not None:
            returns = np.vstack([returns, self.planner.squares(q)])
        if ahead is not None and len(ahead):
            returns = np.vstack([returns, ahead])
        t1 = time.perf_counter()
        gradient = None
        phi = math.nan
        speed = self.goal_speed or self.chair.v_max
        if self.planner is not None:
            phi, gradient = self.planner.evaluate(q)
        elif self.nav is not None:
            phi, gradient = self.nav.evaluate_point(float(q[0]), float(q[1]))
        if gradient is not None:
            speed = speed * min(1.0, max(0.15, phi / self.slow_radius))
        t2 = time.perf_counter()
        obs = Observation(self.time, pose, q, _descent_direction(gradient))
        stick = self.user.command(obs)
        tick = build_tick(
            policy=self._policy(laser, pose),
            q=q,
            theta=self.state.theta,
            chair=self.chair,
            stick=stick,
            gradient=gradient,
            goal_speed=speed,
            returns=returns,
            scans=(laser, ir),
            scan_returns=False,  # returns holds them already
            contact_time=math.inf if self.tracker is None else self.tracker.contact_time,
            nu_prev=self.state.nu,
            dt=self.dt,
            time=self.time,
            stick_stamp=self.time,
            agents=() if self.agents is None else self.agents(self.time),
        )
        decision = self.coordinator.decide(tick)
        if self.planner is not None and self.planner.no_path and decision.mode in _NO_GOAL:
            decision = replace(decision, mode=Mode.NO_PATH)
        t3 = time.perf_counter()
        self.last_scan, self.last_tick, self.last_decision = laser, tick, decision
        nu = apply_limits(decision.nu, self.state.nu, self.chair, self.dt)
        self._nu_next = nu
        u_exec = J(self.state.theta, self.chair.d) @ nu
        violated, violation = self._violations(tick, u_exec)
        clearance = self._clearance
        uh = np.full(2, np.nan) if tick.u_h is None else tick.u_h
        self._rows.append(
            [
                self.time,
                pose[0],
                pose[1],
                pose[2],
                q[0],
                q[1],
                uh[0],
                uh[1],
                decision.u[0],
                decision.u[1],
                decision.nu[0],
                decision.nu[1],
                nu[0],
                nu[1],
                MODES.index(decision.mode.value),
                len(decision.active),
                decision.n_rows,
                clearance,
                violated,
                violation,
                phi,
                max(decision.slack.values(), default=0.0),
                t1 - t0,
                t2 - t1,
                t3 - t2,
            ]
        )
        return decision

    def _policy(self, laser: Scan, pose: NDArray[np.float64]) -> SensorPolicy:
        """The sensor checks for this tick's scans.

        A laser that sees nothing in any beam is taken for a dead one, unless the static map
        itself puts nothing within its range there (an open hall): the chair's map says what a
        working laser must see.
        """
        if np.any(np.isfinite(laser.ranges)) or laser.range_max < DEFAULT_POLICY.blank_range:
            return DEFAULT_POLICY
        if self._static_world is None:
            self._static_world = World(self.world.grid)
        expected = self.laser.scan(self._static_world, pose, self.time, None)
        if np.any(np.isfinite(expected.ranges)):
            return DEFAULT_POLICY
        return _OPEN_SPACE

    def move(self) -> None:
        """Second phase of a tick: integrate the command of :meth:`decide` over the tick."""
        if self._nu_next is None:
            raise RuntimeError("move() before decide()")
        nu, self._nu_next = self._nu_next, None
        x, y, th = integrate(self.state.pose, nu, self.dt)
        self.state = ChairState(x, y, th, float(nu[0]), float(nu[1]))
        t = self.time
        self._ticks += 1
        self.time = self._ticks * self.dt  # no drift from adding dt again and again
        if self.people is not None:
            chair = Body((*self.q,), (*self.velocity,), self.chair.radius)
            self.people.step(t, self.time - t, [chair])

    @property
    def velocity(self) -> NDArray[np.float64]:
        """Velocity of q now, J(θ) ν [m/s]."""
        out: NDArray[np.float64] = J(self.state.theta, self.chair.d) @ self.state.nu
        return out

    def _violations(self, tick: Tick, u: NDArray[np.float64]) -> tuple[int, float]:
        """Rows of the paper (goal unless dropped, active obstacles) the executed u violates.

        Returns:
            The number of violated rows and the largest violation, as a speed along the row's
            unit normal [m/s] (0 when none is violated).
        """
        count = 0
        worst = 0.0
        if tick.grad_phi is not None and not self._goal_rows.dropped(tick):
            g = tick.grad_phi
            along = float(g @ u) / math.hypot(g[0], g[1])
            count += along > 1e-9
            worst = max(worst, along)
        grad, _ = self._obstacle_rows.active(tick)
        if len(grad):
            closing = grad @ u
            count += int(np.count_nonzero(closing > 1e-9))
            worst = max(worst, float(closing.max()))
        return int(count), worst

    def check_end(self) -> None:
        """Last phase of a tick: the clearance now, and whether the episode has ended."""
        q = self.q
        # the clearance at the end of this tick is the one logged at the start of the next
        self._clearance = self.world.clearance(q, self.chair.radius, self.time, max_distance=1.5)
        colliding = self._clearance < 0.0
        if colliding and not self._in_collision:
            self._collisions += 1
            normal = contact_normal(self.world, q, self.time, self.chair.radius + 0.5)
            self._at_fault += at_fault(self.velocity, normal)
        self._in_collision = colliding
        if (
            self.nav is not None
            and math.hypot(*(q - np.asarray(self.nav.goal))) <= self.goal_tolerance
        ):
            self.done, self.reason = True, "goal"
        elif colliding and self.stop_on_collision:
            self.done, self.reason = True, "collision"
        elif self.time >= self.duration - 1e-9:
            self.done, self.reason = True, "timeout"
        elif self.stall_time is not None:
            since, where = self._anchor
            if math.hypot(*(q - where)) >= 0.05:
                self._anchor = (self.time, q)
            elif self.time - since >= self.stall_time:
                self.done, self.reason = True, "stalled"

    # ------------------------------------------------------------------ episodes

    def run(self, seed: int | None = None) -> Episode:
        """Reset and run until the goal, a collision or the time limit.

        Metrics: ``reached``, ``reason`` (goal, collision, timeout, stalled), ``time`` [s],
        ``path_length`` of q [m], ``min_clearance`` [m], ``collisions`` (events), split into
        ``collisions_at_fault`` (the chair's q moving toward what it hit at contact, see
        :mod:`qpshare.sim.contact`) and ``collisions_struck`` (hit while at rest or moving
        along or away),
        ``mean_deviation`` (mean ‖u − u_h‖ while the user drives) [m/s], ``interventions``
        (stretches in which the command differs from the user's), ``goal_progress`` (fraction
        of φ at the start removed), ``violated_ticks`` (ticks whose executed velocity violates
        a paper row), ``solve_time_median`` and ``solve_time_p99`` [s], ``slack_ticks`` (ticks
        in which a behaviour gave way) and ``max_slack`` (its largest slack).

        Args:
            seed: Seed of the episode.

        Returns:
            The episode.
        """
        self.reset(seed)
        while not self.done:
            self.step()
        return self.episode()

    def log(self) -> dict[str, NDArray[np.float64]]:
        """The log so far, as arrays."""
        arr = np.asarray(self._rows, dtype=float).reshape(-1, len(LOG_COLUMNS))
        return {c: arr[:, i].copy() for i, c in enumerate(LOG_COLUMNS)}

    def episode(self) -> Episode:
        """The log and metrics of the episode so far."""
        log = self.log()
        q = np.stack([log["qx"], log["qy"]], axis=1)
        q_end = self.q
        path = np.vstack([q, q_end]) if len(q) else q_end.reshape(1, 2)
        uh = np.stack([log["uhx"], log["uhy"]], axis=1)
        u = np.stack([log["ux"], log["uy"]], axis=1)
        driving = np.all(np.isfinite(uh), axis=1)
        dev = np.hypot(*(u - uh).T)
        differs = driving & (dev > 1e-6)
        interventions = int(
            np.sum(differs[1:] & ~differs[:-1]) + (differs[0] if len(differs) else 0)
        )
        phi = log["phi"]
        progress = math.nan
        if self.nav is not None and len(phi) and phi[0] > 0:
            progress = float((phi[0] - float(self.nav.value(q_end))) / phi[0])
        t_decide = log["t_decide"]
        metrics: dict[str, Any] = {
            "reached": self.reason == "goal",
            "reason": self.reason,
            "time": float(self.time),
            "path_length": float(np.sum(np.hypot(*np.diff(path, axis=0).T))),
            "min_clearance": float(np.min(log["clearance"])) if len(q) else math.nan,
            "collisions": self._collisions,
            "collisions_at_fault": self._at_fault,
            "collisions_struck": self._collisions - self._at_fault,
            "mean_deviation": float(np.mean(dev[driving])) if driving.any() else math.nan,
            "user_ticks": int(driving.sum()),
            "interventions": interventions,
            "goal_progress": progress,
            "violated_ticks": int(np.sum(log["violated"] > 0)),
            "max_violation": float(np.max(log["violation"])) if len(q) else 0.0,
            "solve_time_median": float(np.median(t_decide)) if len(q) else math.nan,
            "solve_time_p99": float(np.percentile(t_decide, 99)) if len(q) else math.nan,
            "slack_ticks": int(np.sum(log["slack"] > 0)),
            "max_slack": float(np.max(log["slack"])) if len(q) else 0.0,
            "ticks": len(q),
        }
        return Episode(log, metrics, self.seed)
