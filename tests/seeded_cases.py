"""Seeded episodes whose logs were recorded before the performance work (issue 16).

The cases cover the built-in scenarios with the default map-aware ``qp``, the paper's heuristic,
the barrier QP without the layer, a user model that drives, a shared map, and a study task (two
users, two coordinators on a room episode).  ``python tests/seeded_cases.py`` records them into
``tests/data/seeded_logs.npz`` and the room with walkers into ``seeded_people_logs.npz``; record
again only for a change that is meant to move behaviour, and say so in the commit.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from qpshare.apps.study import StudyConfig
from qpshare.apps.study.tasks import METRIC_COLUMNS, run_episode_task, tasks_of
from qpshare.sim.episode import LOG_COLUMNS, TIMING_COLUMNS
from qpshare.sim.scenarios import COORDINATORS, load_scenario

DATA = Path(__file__).parent / "data"
RECORDING = DATA / "seeded_logs.npz"
PEOPLE_RECORDING = DATA / "seeded_people_logs.npz"
PEOPLE_SCENARIO = DATA / "seeded_people_room.yaml"
PEOPLE_SEEDS = (0, 1)
SCENARIOS = Path(__file__).parents[1] / "qpshare" / "sim" / "scenarios"

# (name, scenario file, coordinator or None for the file's own, seed, duration cap [s])
EPISODES: tuple[tuple[str, str, str | None, int, float], ...] = (
    ("room_qp", "paper_room.yaml", None, 0, 60.0),
    ("room_paper", "paper_room.yaml", "paper", 1, 30.0),
    ("doorway_barrier", "corridor_doorway.yaml", "qp-barrier", 2, 30.0),
    ("room_user_nomap", "paper_room_user.yaml", "qp-nomap", 3, 30.0),
    ("willow_qp", "willow_corridor.yaml", None, 4, 30.0),
)
UNTIMED = [c for c in LOG_COLUMNS if c not in TIMING_COLUMNS]
CLOCK_METRICS = ("solve_time_median", "solve_time_p99")


def episode_log(file: str, coordinator: str | None, seed: int, cap: float) -> dict[str, Any]:
    """The untimed log columns of one seeded episode of a built-in scenario."""
    scenario = load_scenario(SCENARIOS / file)
    if coordinator is not None:
        scenario = scenario.with_coordinator(dict(COORDINATORS[coordinator]))
    scenario.duration = min(scenario.duration, cap)
    ep = scenario.simulator().run(seed)
    return {c: np.asarray(ep.log[c], dtype=float) for c in UNTIMED}


def study_rows() -> NDArray[np.float64]:
    """The untimed metrics of a small study task, one row per (user, coordinator)."""
    config = StudyConfig(
        families=("room",),
        episodes=1,
        users=("careless", "noisy"),
        coordinators=("paper", "qp-barrier"),
        time_limit=20.0,
    )
    (task,) = tasks_of(config)
    names = [c for c in METRIC_COLUMNS if c not in CLOCK_METRICS and c != "reason"]
    rows = run_episode_task(task)
    assert all(not r["error"] for r in rows), [r["error"] for r in rows]
    return np.array([[float(r[c]) for c in names] for r in rows])


def people_log(seed: int) -> dict[str, NDArray[np.float64]]:
    """The untimed log of the room with a moving circle and two walkers, and where they end."""
    sim = load_scenario(PEOPLE_SCENARIO).simulator()
    assert sim.people is not None
    log = {c: np.asarray(v, dtype=float) for c, v in sim.run(seed).log.items()}
    out = {c: v for c, v in log.items() if c not in TIMING_COLUMNS}
    out["people"] = sim.people.position.copy()
    out["pvel"] = sim.people.velocity.copy()
    return out


def record_people() -> Path:
    """Run the walkers' room for each seed and write its recording."""
    arrays = {
        f"{seed}/{column}": values
        for seed in PEOPLE_SEEDS
        for column, values in people_log(seed).items()
    }
    np.savez_compressed(PEOPLE_RECORDING, **arrays)  # type: ignore[arg-type]
    return PEOPLE_RECORDING


def record() -> Path:
    """Run every case of the scenarios and the study task and write the recording."""
    arrays: dict[str, NDArray[np.float64]] = {}
    for name, file, coordinator, seed, cap in EPISODES:
        for column, values in episode_log(file, coordinator, seed, cap).items():
            arrays[f"{name}/{column}"] = values
    arrays["study"] = study_rows()
    RECORDING.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(RECORDING, **arrays)  # type: ignore[arg-type]
    return RECORDING


if __name__ == "__main__":
    sys.exit(print(record(), record_people()))
