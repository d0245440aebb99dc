"""The comparison study: seeded, paired episodes over maps × users × coordinators × a grid.

Modules by job: :mod:`~qpshare.apps.study.episodes` (the seeded geometry of an episode and the
user models' settings), :mod:`~qpshare.apps.study.config` (what a study asks, study files),
:mod:`~qpshare.apps.study.tasks` (one episode as a unit of work, and its rows),
:mod:`~qpshare.apps.study.engine` (Dask, this process, or the former process pool),
:mod:`~qpshare.apps.study.output` (CSV, sidecar, Parquet) and
:mod:`~qpshare.apps.study.runner` (:func:`run_study`).
"""

from __future__ import annotations

from .config import (
    GRID_PARAMETERS,
    StudyConfig,
    StudyError,
    applies,
    count_argument,
    load_study_file,
    study_options,
)
from .engine import ENGINES, run_tasks
from .episodes import (
    FAMILIES,
    STALL_TIME,
    STUDY_COORDINATORS,
    USERS,
    EpisodePlan,
    plan_episode,
    user_spec,
)
from .output import sidecar_path, summary_path
from .runner import run_study, write_summary
from .tasks import KEY_COLUMNS, METRIC_COLUMNS, EpisodeTask, columns, run_episode_task, tasks_of

COLUMNS = columns()
"""The columns of a study without a grid."""

__all__ = [
    "COLUMNS",
    "ENGINES",
    "FAMILIES",
    "GRID_PARAMETERS",
    "KEY_COLUMNS",
    "METRIC_COLUMNS",
    "STALL_TIME",
    "STUDY_COORDINATORS",
    "USERS",
    "EpisodePlan",
    "EpisodeTask",
    "StudyConfig",
    "StudyError",
    "applies",
    "columns",
    "count_argument",
    "load_study_file",
    "plan_episode",
    "run_episode_task",
    "run_study",
    "run_tasks",
    "sidecar_path",
    "study_options",
    "summary_path",
    "tasks_of",
    "user_spec",
    "write_summary",
]
