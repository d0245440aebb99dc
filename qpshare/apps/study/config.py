"""What a study asks for: families, users, coordinators, episodes and parameter grids.

A :class:`StudyConfig` is validated as it is made, comes from keyword arguments or from a study
file (YAML, :func:`load_study_file`), and is what the output's sidecar records: a resume is
allowed only when the sidecar says the same (:meth:`StudyConfig.difference`).

A parameter grid sweeps coordinator parameters; every combination is a column of the output.
``delta``, ``phi_limit_deg`` and ``gamma_limit_deg`` apply to every coordinator; ``barrier_gain``
and ``c_min`` to the coordinators with barrier rows.  A coordinator is not run again for the
values of a parameter that does not apply to it: its rows leave that column empty.
"""

from __future__ import annotations

import argparse
import itertools
import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from qpshare.control.chair import ChairParams
from qpshare.errors import QPShareError
from qpshare.sim.scenarios import COORDINATORS, make_coordinator

from .episodes import FAMILIES, STUDY_COORDINATORS, USERS

__all__ = [
    "GRID_PARAMETERS",
    "StudyConfig",
    "StudyError",
    "applies",
    "count_argument",
    "load_study_file",
    "study_options",
]

GRID_PARAMETERS = ("delta", "phi_limit_deg", "gamma_limit_deg", "barrier_gain", "c_min")
"""Coordinator parameters a study file may sweep (the limits in degrees)."""
_BARRIER_ONLY = ("barrier_gain", "c_min")
_FILE_KEYS = {
    "out",
    "families",
    "episodes",
    "users",
    "coordinators",
    "seed",
    "time_limit",
    "grid",
    "workers",
    "scheduler",
    "parquet",
}
_KEYED = ("families", "users", "coordinators", "seed", "time_limit", "grid")
"""The fields a resume must repeat; ``episodes`` may grow (episodes are seeded by index)."""


class StudyError(QPShareError, ValueError):
    """A study is asked with invalid options, or a resume does not match its output."""


def applies(parameter: str, coordinator: str) -> bool:
    """Whether a grid parameter changes a named coordinator.

    Args:
        parameter: One of :data:`GRID_PARAMETERS`.
        coordinator: A name of :data:`qpshare.sim.scenarios.COORDINATORS`.

    Returns:
        True for the common parameters, and for the barrier ones on a coordinator with barrier
        rows.
    """
    if parameter in _BARRIER_ONLY:
        return "barrier_gain" in COORDINATORS[coordinator]
    return True


def _names(value: Any, option: str, allowed: Sequence[str]) -> tuple[str, ...]:
    if isinstance(value, str) or not isinstance(value, Sequence) or not value:
        raise StudyError(f"{option}: expected a non-empty list of names from {list(allowed)}")
    names = tuple(str(v) for v in value)
    for v in names:
        if v not in allowed:
            raise StudyError(f"{option}: unknown name '{v}'; choose from {list(allowed)}")
    if len(set(names)) != len(names):
        raise StudyError(f"{option}: a name is repeated in {list(names)}")
    return names


def _count(value: Any, option: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise StudyError(f"{option} must be a whole number of at least 1, not {value!r}")
    return value


@dataclass(frozen=True)
class StudyConfig:
    """A validated study.

    Attributes:
        families: Map families of :data:`~qpshare.apps.study.episodes.FAMILIES`.
        episodes: Episodes per family.
        users: User models.
        coordinators: Coordinator names.
        seed: Seed of the study.
        time_limit: Cap on every episode's duration [s], or None for the planned duration.
        grid: Parameter name to its values (floats); empty for no sweep.
    """

    families: tuple[str, ...] = tuple(FAMILIES)
    episodes: int = 200
    users: tuple[str, ...] = USERS
    coordinators: tuple[str, ...] = STUDY_COORDINATORS
    seed: int = 0
    time_limit: float | None = None
    grid: Mapping[str, tuple[float, ...]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "families", _names(self.families, "families", list(FAMILIES)))
        set_(self, "users", _names(self.users, "users", USERS))
        set_(self, "coordinators", _names(self.coordinators, "coordinators", list(COORDINATORS)))
        set_(self, "episodes", _count(self.episodes, "episodes"))
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise StudyError(f"seed must be a whole number of at least 0, not {self.seed!r}")
        if self.time_limit is not None:
            t = self.time_limit
            if isinstance(t, bool) or not isinstance(t, int | float) or not t > 0:
                raise StudyError(f"time_limit must be a positive number of seconds, not {t!r}")
            set_(self, "time_limit", float(t))
        set_(self, "grid", _grid(self.grid, self.coordinators))

    def combinations(self) -> Iterator[dict[str, float]]:
        """Every combination of the grid's values (one empty one without a grid)."""
        keys = list(self.grid)
        for values in itertools.product(*(self.grid[k] for k in keys)):
            yield dict(zip(keys, values, strict=True))

    def runs_in(self, combination: Mapping[str, float]) -> tuple[str, ...]:
        """The coordinators a combination runs: those it changes, or its first of the rest.

        A coordinator to which a swept parameter does not apply runs only with that parameter's
        first value, so no run is repeated.
        """
        return tuple(
            c
            for c in self.coordinators
            if all(applies(k, c) or v == self.grid[k][0] for k, v in combination.items())
        )

    def to_json(self) -> dict[str, Any]:
        """The sidecar mapping (what a resume must repeat, and the episode count)."""
        return {
            "families": list(self.families),
            "episodes": self.episodes,
            "users": list(self.users),
            "coordinators": list(self.coordinators),
            "seed": self.seed,
            "time_limit": self.time_limit,
            "grid": {k: list(v) for k, v in self.grid.items()},
        }

    def difference(self, recorded: Mapping[str, Any]) -> str | None:
        """How this study differs from a sidecar's, or None if a resume may go on.

        Args:
            recorded: The ``study`` mapping of a sidecar.

        Returns:
            A phrase naming the differences, e.g. ``"seed 5 (the file has 0)"``.
        """
        mine = self.to_json()
        diffs = [
            f"{k} {_show(mine[k])} (the file has {_show(recorded.get(k))})"
            for k in _KEYED
            if _canon(recorded.get(k)) != _canon(mine[k])
        ]
        return "; ".join(diffs) if diffs else None


def _canon(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _canon(v) for k, v in sorted(value.items())}
    if isinstance(value, list | tuple):
        return [_canon(v) for v in value]
    if isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    return value


def _show(value: Any) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(map(str, value)) + "]"
    if isinstance(value, dict):
        return (
            "{" + ", ".join(f"{k}: {_show(v)}" for k, v in value.items()) + "}" if value else "{}"
        )
    return "none" if value is None else str(value)


def _grid(grid: Any, coordinators: tuple[str, ...]) -> dict[str, tuple[float, ...]]:
    if not isinstance(grid, Mapping):
        raise StudyError("grid: expected a mapping of parameter name to a list of values")
    chair = ChairParams()
    out: dict[str, tuple[float, ...]] = {}
    for key, values in grid.items():
        if key not in GRID_PARAMETERS:
            raise StudyError(f"grid: unknown parameter '{key}'; choose from {GRID_PARAMETERS}")
        if not isinstance(values, Sequence) or isinstance(values, str) or not values:
            raise StudyError(f"grid: {key} expects a non-empty list of numbers")
        nums = []
        for v in values:
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise StudyError(f"grid: {key} has a value that is not a number: {v!r}")
            nums.append(float(v))
        if len(set(nums)) != len(nums):
            raise StudyError(f"grid: {key} repeats a value in {nums}")
        if not any(applies(key, c) for c in coordinators):
            raise StudyError(f"grid: {key} changes none of the coordinators {list(coordinators)}")
        for c in coordinators:  # a bad value fails here, once, not in every episode
            if applies(key, c):
                for v in nums:
                    try:
                        make_coordinator({**COORDINATORS[c], key: v}, chair, "grid")
                    except QPShareError as exc:
                        raise StudyError(f"grid: {key} = {v:g} is invalid for {c}: {exc}") from exc
        out[str(key)] = tuple(nums)
    return out


def load_study_file(path: str | Path) -> dict[str, Any]:
    """The options of a study file (YAML), validated.

    The file may name ``families``, ``episodes``, ``users``, ``coordinators``, ``seed``,
    ``time_limit`` and ``grid`` (of :class:`StudyConfig`), and ``out``, ``workers``,
    ``scheduler`` and ``parquet`` (of the run).

    Args:
        path: The file.

    Returns:
        The options it names, as keyword arguments of :func:`~qpshare.apps.study.run_study`
        (with ``out`` resolved relative to the file's folder).

    Raises:
        StudyError: The file is missing, not YAML, or names an unknown or invalid option.
    """
    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text())
    except OSError as exc:
        raise StudyError(f"{p}: cannot read the study file ({exc.strerror})") from exc
    except yaml.YAMLError as exc:
        raise StudyError(f"{p}: not a YAML file ({str(exc).splitlines()[0]})") from exc
    if not isinstance(data, dict):
        raise StudyError(f"{p}: expected a mapping of study options")
    unknown = sorted(set(data) - _FILE_KEYS)
    if unknown:
        raise StudyError(f"{p}: unknown option '{unknown[0]}'; choose from {sorted(_FILE_KEYS)}")
    kw = dict(data)
    if "out" in kw:
        kw["out"] = p.parent / str(kw["out"])
    if "workers" in kw:
        kw["workers"] = _count(kw["workers"], f"{p}: workers")
    try:
        StudyConfig(**{k: v for k, v in kw.items() if k in _KEYED or k == "episodes"})
    except StudyError as exc:
        raise StudyError(f"{p}: {exc}") from exc
    return kw


def study_options(
    file: str | Path | None, given: Mapping[str, Any], *, parquet: bool = False
) -> dict[str, Any]:
    """The keyword arguments of :func:`~qpshare.apps.study.run_study` from the command line.

    Args:
        file: A study file, or None.
        given: Command-line options, None where not given; they win over the file's.
        parquet: ``--parquet`` was given.

    Returns:
        The options, with ``out`` (``runs/study.csv``), ``scheduler`` (``local``) and
        ``parquet`` always set.
    """
    options = load_study_file(file) if file else {}
    options.update({k: v for k, v in given.items() if v is not None})
    options.setdefault("out", "runs/study.csv")
    options.setdefault("scheduler", "local")
    options["parquet"] = bool(parquet or options.get("parquet", False))
    return options


def count_argument(text: str) -> int:
    """An argparse type: a whole number of at least 1 (``--workers``, ``--episodes``)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, not '{text}'") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, not {value}")
    return value
