"""A Gymnasium environment: a learning agent holds the stick, a coordinator may filter it.

The agent's action is the stick (forward, left) in [-1, 1]²; with ``safety_filter=True`` it
passes through a coordinator (the QP by default) before it reaches the chair, the QP as the
safety layer of a learning agent; without, it goes straight to the chair's motor controller,
which only applies the chair's speed and acceleration limits.  The simulator, its sensors and
its collision test are those of :mod:`qpshare.sim`.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from qpshare.control.coordinators import Coordinator
from qpshare.errors import QPShareError
from qpshare.sim.scenarios import COORDINATORS, Scenario, load_scenario, make_coordinator
from qpshare.sim.simulator import Simulator
from qpshare.sim.users import Observation

__all__ = ["ActionUser", "SharedControlEnv"]


class ActionUser:
    """The simulator's user: the agent's last action."""

    def __init__(self) -> None:
        self.stick: tuple[float, float] = (0.0, 0.0)

    def reset(self, rng: np.random.Generator) -> None:
        """Centre the stick."""
        self.stick = (0.0, 0.0)

    def command(self, obs: Observation) -> tuple[float, float] | None:
        """The action, or None when it is exactly centred."""
        return None if self.stick == (0.0, 0.0) else self.stick


class SharedControlEnv(gym.Env[dict[str, NDArray[Any]], NDArray[np.float32]]):
    """Drive a scenario's chair to its goal with the stick, optionally through a safety filter.

    Observation (a dict): ``ranges`` the laser's ranges [m] (n,), ``valid`` 1 where a beam's
    range means something (a return, or nothing within range), 0 for an invalid reading, whose
    range is given as 0 and must not be read as free space; ``goal`` the goal relative to q in
    the chair's frame (forward, left) [m]; ``velocity`` the chair's (v [m/s], ω [rad/s]).

    Reward per step: ``progress_weight`` × the decrease of φ [m], minus ``time_penalty`` × dt,
    minus ``collision_penalty`` at a collision, plus ``goal_reward`` at the goal.  The episode
    terminates at the goal or a collision and is truncated at ``max_time``.

    ``info``: ``intervened`` (the commanded velocity of q differs from the stick's by more
    than 1 mm/s), ``mode`` (the coordinator's mode, ``manual``/``idle`` without the filter),
    ``phi`` [m], ``reason`` (``goal``, ``collision``, ``timeout`` or ``""``), ``time`` [s].

    Args:
        scenario: Built-in scenario name, scenario file, or a loaded
            :class:`~qpshare.sim.scenarios.Scenario`; it must have a goal.
        safety_filter: Pass the action through ``coordinator``.
        coordinator: Name in :data:`~qpshare.sim.scenarios.COORDINATORS`.
        render_mode: None, ``"rgb_array"`` or ``"human"`` (the drive window).
        progress_weight: Reward per metre of φ removed.
        time_penalty: Penalty per second.
        collision_penalty: Penalty of a collision.
        goal_reward: Reward of reaching the goal.
        max_time: Time limit [s]; the scenario's duration by default.

    Raises:
        QPShareError: The scenario has no goal, or the coordinator or render mode is unknown.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 20}  # noqa: RUF012

    def __init__(
        self,
        scenario: str | Scenario = "paper_room",
        *,
        safety_filter: bool = False,
        coordinator: str = "qp",
        render_mode: str | None = None,
        progress_weight: float = 1.0,
        time_penalty: float = 0.1,
        collision_penalty: float = 10.0,
        goal_reward: float = 10.0,
        max_time: float | None = None,
    ) -> None:
        self.scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        nav = self.scenario.navigation()
        if nav is None:
            raise QPShareError(f"scenario '{self.scenario.name}' has no goal to drive to")
        if coordinator not in COORDINATORS:
            raise QPShareError(
                f"unknown coordinator '{coordinator}'; choose one of {sorted(COORDINATORS)}"
            )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise QPShareError(
                f"render_mode: expected None, 'rgb_array' or 'human', got {render_mode!r}"
            )
        self.render_mode = render_mode
        self.safety_filter = safety_filter
        self.coordinator_name = coordinator if safety_filter else "none"
        self.progress_weight = float(progress_weight)
        self.time_penalty = float(time_penalty)
        self.collision_penalty = float(collision_penalty)
        self.goal_reward = float(goal_reward)
        chair = self.scenario.chair
        self._user = ActionUser()
        self.sim: Simulator = self.scenario.simulator()
        self.sim.user = self._user
        self.sim.duration = self.scenario.duration if max_time is None else float(max_time)
        self.sim.stop_on_collision = True
        self.sim.stall_time = None  # the time limit alone truncates
        filt: Coordinator
        if safety_filter:
            filt = make_coordinator(COORDINATORS[coordinator], chair)
        else:
            from qpshare.control.coordinators_passthrough import PassThroughCoordinator

            filt = PassThroughCoordinator(chair, follow_plan=False)
        self.sim.coordinator = filt
        self.metadata = {**type(self).metadata, "render_fps": round(1.0 / self.sim.dt)}
        n = len(self.sim.laser.angles)
        big = np.float32(1e6)
        limits = np.array([chair.v_max, chair.omega_max], dtype=np.float32)
        self._velocity_space = spaces.Box(-limits, limits, (2,), np.float32)
        self.observation_space: spaces.Dict = spaces.Dict(  # type: ignore[assignment]
            {
                "ranges": spaces.Box(0.0, self.sim.laser.range_max, (n,), np.float32),
                "valid": spaces.MultiBinary(n),
                "goal": spaces.Box(-big, big, (2,), np.float32),
                "velocity": self._velocity_space,
            }
        )
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self._obs_rng = np.random.default_rng(0)
        self._phi = 0.0
        self._renderer: Any = None
        self._window: Any = None
        self._clock: Any = None

    # ------------------------------------------------------------------ gymnasium API

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, NDArray[Any]], dict[str, Any]]:
        """Start an episode at the scenario's start; the seed fixes sensor noise."""
        super().reset(seed=seed)
        sim_seed = int(self.np_random.integers(2**31 - 1))
        self.sim.reset(sim_seed)
        self._obs_rng = np.random.default_rng([sim_seed, 1])
        self._phi = float(self._nav_value())
        info = {"intervened": False, "mode": "idle", "phi": self._phi, "reason": "", "time": 0.0}
        if self.render_mode == "human":
            self.render()
        return self._observation(), info

    def step(
        self, action: NDArray[np.float32]
    ) -> tuple[dict[str, NDArray[Any]], float, bool, bool, dict[str, Any]]:
        """One tick of the simulator with the action as the stick."""
        a = np.clip(np.asarray(action, dtype=float).reshape(2), -1.0, 1.0)
        if not np.all(np.isfinite(a)):
            raise QPShareError(f"action: expected finite (forward, left), got {action!r}")
        self._user.stick = (float(a[0]), float(a[1]))
        decision = self.sim.step()
        tick = self.sim.last_tick
        u_h = np.zeros(2) if tick is None or tick.u_h is None else tick.u_h
        phi = float(self._nav_value())
        reason = self.sim.reason if self.sim.done else ""
        reward = self.progress_weight * (self._phi - phi) - self.time_penalty * self.sim.dt
        if reason == "collision":
            reward -= self.collision_penalty
        elif reason == "goal":
            reward += self.goal_reward
        self._phi = phi
        info = {
            "intervened": bool(np.hypot(*(decision.u - u_h)) > 1e-3),
            "mode": decision.mode.value,
            "phi": phi,
            "reason": reason,
            "time": float(self.sim.time),
        }
        if self.render_mode == "human":
            self.render()
        return (
            self._observation(),
            float(reward),
            reason in ("goal", "collision"),
            reason == "timeout",
            info,
        )

    def render(self) -> NDArray[np.uint8] | None:
        """An RGB frame (``rgb_array``), or a frame shown in the drive window (``human``)."""
        if self.render_mode is None:
            gym.logger.warn("render() without a render_mode: pass render_mode='rgb_array'")
            return None
        from qpshare.envs.rendering import EnvView, draw_env

        view = EnvView(
            self.render_mode,
            self.sim,
            self.scenario,
            self.safety_filter,
            self.coordinator_name,
            int(self.metadata["render_fps"]),
        )
        frame, self._renderer, self._window, self._clock = draw_env(
            view, self._renderer, self._window, self._clock
        )
        return frame

    def close(self) -> None:
        """Close the window, if one is open."""
        if self._window is not None:
            import pygame

            pygame.display.quit()
            self._window = None

    # ------------------------------------------------------------------ observation

    def _nav_value(self) -> float:
        nav = self.scenario.navigation()
        assert nav is not None
        return float(nav.value(self.sim.q))

    def _observation(self) -> dict[str, NDArray[Any]]:
        sim = self.sim
        scan = sim.laser.scan(sim.world, sim.state.pose, sim.time, self._obs_rng)
        r = scan.ranges
        valid = ~np.isnan(r)
        ranges = np.where(np.isposinf(r), scan.range_max, r)
        ranges = np.where(np.isneginf(ranges), scan.range_min, ranges)
        ranges = np.where(valid, np.clip(ranges, 0.0, scan.range_max), 0.0)
        nav = self.scenario.navigation()
        assert nav is not None
        th = sim.state.theta
        d = np.asarray(nav.goal) - sim.q
        c, s = math.cos(th), math.sin(th)
        goal = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
        space = self._velocity_space
        velocity = np.clip(sim.state.nu, space.low, space.high)
        return {
            "ranges": ranges.astype(np.float32),
            "valid": valid.astype(np.int8),
            "goal": goal.astype(np.float32),
            "velocity": velocity.astype(np.float32),
        }
