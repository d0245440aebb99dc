"""One unit of work of the study: an episode (and a grid combination), its rows, its failures.

An episode task runs every user model and coordinator of one episode, so its navigation
function is built once; it returns one row per run.  A run that raises is a row too, with its
metrics empty and the error in the ``error`` column: failures are data, and the study goes on.

Each worker process keeps the maps and the last episodes' scenarios (with their navigation
functions) in a cache keyed by map family and episode, so a map is read once per worker, and the
combinations of a sweep that land on the same worker share an episode's navigation function.
"""

from __future__ import annotations

import time
import traceback
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

from qpshare.sim.scenarios import COORDINATORS, Scenario, load_scenario

from .config import StudyConfig, applies
from .episodes import STALL_TIME, EpisodePlan, plan_episode, user_spec

__all__ = [
    "KEY_COLUMNS",
    "METRIC_COLUMNS",
    "EpisodeTask",
    "columns",
    "run_episode_task",
    "tasks_of",
]

METRIC_COLUMNS = (
    "reached",
    "reason",
    "time",
    "path_length",
    "min_clearance",
    "collisions",
    "collisions_at_fault",
    "collisions_struck",
    "mean_deviation",
    "user_ticks",
    "interventions",
    "goal_progress",
    "violated_ticks",
    "max_violation",
    "solve_time_median",
    "solve_time_p99",
    "ticks",
)
KEY_COLUMNS = ("family", "episode", "user", "coordinator")


def columns(grid_keys: tuple[str, ...] = ()) -> tuple[str, ...]:
    """The output's columns: the run's key, the swept parameters, the metrics, error, clock."""
    return (
        *KEY_COLUMNS,
        *grid_keys,
        "seed",
        *METRIC_COLUMNS,
        "error",
        "wall_time",
    )


@dataclass(frozen=True)
class EpisodeTask:
    """One episode with one grid combination: every user times the coordinators it runs.

    Attributes:
        family: Map family.
        episode: Index within the family.
        base_seed: Seed of the study.
        users: User models.
        coordinators: Coordinators this combination runs.
        params: The grid combination, as (name, value) pairs.
        time_limit: Cap on the episode's duration [s], or None.
    """

    family: str
    episode: int
    base_seed: int
    users: tuple[str, ...]
    coordinators: tuple[str, ...]
    params: tuple[tuple[str, float], ...] = ()
    time_limit: float | None = None

    @property
    def name(self) -> str:
        """A readable, unique task key (for the scheduler)."""
        combo = "-".join(f"{k}={v:g}" for k, v in self.params)
        return f"episode-{self.family}-{self.episode}" + (f"-{combo}" if combo else "")

    def run_params(self, coordinator: str) -> dict[str, float]:
        """The parameters of the combination that apply to a coordinator."""
        return {k: v for k, v in self.params if applies(k, coordinator)}

    def keys(self) -> list[tuple[str, ...]]:
        """The key of every run (as the CSV spells it), in the order they run."""
        out = []
        for user in self.users:
            for c in self.coordinators:
                mine = self.run_params(c)
                cells = [str(mine[k]) if k in mine else "" for k, _ in self.params]
                out.append((self.family, str(self.episode), user, c, *cells))
        return out

    def error_rows(self, error: str) -> list[dict[str, Any]]:
        """The task's rows when it failed as a whole (e.g. its worker was lost too often)."""
        rows = []
        for user in self.users:
            for c in self.coordinators:
                row = self._row(user, c, seed="")
                row.update(error=error, wall_time=0.0)
                rows.append(row)
        return rows

    def _row(self, user: str, coordinator: str, seed: int | str) -> dict[str, Any]:
        row: dict[str, Any] = {
            "family": self.family,
            "episode": self.episode,
            "user": user,
            "coordinator": coordinator,
        }
        mine = self.run_params(coordinator)
        row.update({k: mine.get(k, "") for k, _ in self.params})
        row["seed"] = seed
        return row


def tasks_of(config: StudyConfig) -> list[EpisodeTask]:
    """Every task of a study, episode by episode (each family's first episodes first)."""
    combos = list(config.combinations())
    return [
        EpisodeTask(
            f,
            e,
            config.seed,
            config.users,
            config.runs_in(combo),
            tuple(combo.items()),
            config.time_limit,
        )
        for e in range(config.episodes)
        for f in config.families
        for combo in combos
    ]


@lru_cache(maxsize=4)
def _scenario(
    family: str, episode: int, base_seed: int, time_limit: float | None
) -> tuple[EpisodePlan, Scenario]:
    plan = plan_episode(family, episode, base_seed)
    spec = dict(plan.spec, user={"type": "autonomous"}, stall_time=STALL_TIME)
    if time_limit is not None:
        spec["duration"] = min(float(spec["duration"]), time_limit)
    base = load_scenario(spec)
    base.navigation()
    return plan, base


def _error(exc: BaseException) -> str:
    where = traceback.extract_tb(exc.__traceback__)[-1:]
    at = f" at {where[0].name}:{where[0].lineno}" if where else ""
    return f"{type(exc).__name__}: {exc}{at}".replace("\n", " ")


def run_episode_task(task: EpisodeTask) -> list[dict[str, Any]]:
    """Run one episode with every user and coordinator of the task (a worker's unit of work).

    Args:
        task: The episode and grid combination.

    Returns:
        One row per (user, coordinator), with :func:`columns`; a run (or the episode's plan)
        that raised has its metrics empty and the error in ``error``.
    """
    try:
        plan, base = _scenario(task.family, task.episode, task.base_seed, task.time_limit)
        users = {u: user_spec(u, plan) for u in task.users}
    except Exception as exc:
        return task.error_rows(_error(exc))
    rows = []
    for user in task.users:
        for name in task.coordinators:
            row = task._row(user, name, plan.seed)
            t0 = time.perf_counter()
            try:
                spec = {**COORDINATORS[name], **task.run_params(name)}
                scenario = base.with_coordinator(spec)
                scenario.user_spec = users[user]
                ep = scenario.simulator().run(plan.seed)
                row.update({k: ep.metrics[k] for k in METRIC_COLUMNS})
                row["error"] = ""
            except Exception as exc:
                row["error"] = _error(exc)
            row["wall_time"] = time.perf_counter() - t0
            rows.append(row)
    return rows
