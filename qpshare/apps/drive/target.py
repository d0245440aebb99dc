"""What ``qpshare drive`` drives: a scenario, or a bare map with the chair in its roomiest spot."""

from __future__ import annotations

from pathlib import Path

import yaml

from qpshare.planning.builtin_maps import BUILTIN_MAPS, builtin_map
from qpshare.planning.mapfile import load_map
from qpshare.sim.scenarios import BUILTIN_SCENARIOS, COORDINATORS, Scenario, load_scenario

from ..mapinfo import map_info

__all__ = ["open_target"]


def _is_map_file(path: Path) -> bool:
    """Whether a YAML file is a ROS map_server file (it names an image) rather than a scenario."""
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError):
        return False
    return isinstance(data, dict) and "image" in data and "start" not in data


def open_target(target: str | None) -> Scenario:
    """The scenario to drive.

    Args:
        target: A built-in scenario name or scenario file; a built-in map name or ROS map YAML
            file (the chair starts at rest in the roomiest cell of the largest free region,
            facing +x, without a goal, with the ``qp`` coordinator, in a 120 s scenario);
            None for ``paper_room``.

    Returns:
        The scenario.

    Raises:
        ScenarioError: The scenario file is invalid.
        MapError: The map file is invalid or has no room for the chair.
    """
    name = target or "paper_room"
    if name in BUILTIN_SCENARIOS:
        return load_scenario(name)
    path = Path(name)
    if name in BUILTIN_MAPS or (path.is_file() and _is_map_file(path)):
        builtin = name in BUILTIN_MAPS
        grid = builtin_map(name) if builtin else load_map(path)
        x, y = (float(v) for v in map_info(grid, goals=1).goals[0])
        return load_scenario(
            {
                "name": name if builtin else path.stem,
                "map": name if builtin else str(path.resolve()),
                "start": [x, y, 0.0],
                "duration": 120.0,
                "coordinator": dict(COORDINATORS["qp"]),
            }
        )
    return load_scenario(name)
