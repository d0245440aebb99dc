"""Shared fixtures: the real ROS maps in ../shared/maps beside the checkout."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]


def maps_dir() -> Path:
    """Folder of the shared real maps (``QPSHARE_MAPS`` overrides)."""
    return Path(os.environ.get("QPSHARE_MAPS", ROOT.parent / "shared" / "maps"))


def map_yamls() -> list[Path]:
    """The YAML file of every shared map; fails under CI when the folder is missing."""
    folder = maps_dir()
    found = sorted(folder.glob("*/*.yaml")) if folder.is_dir() else []
    if not found and os.environ.get("CI"):
        raise RuntimeError(f"no shared maps found in {folder}")
    return found


_PARAMS: list[Path | None] = [*map_yamls()] or [None]


@pytest.fixture(params=_PARAMS, ids=lambda p: p.parent.name if p else "no-maps")
def real_map(request: pytest.FixtureRequest) -> Path:
    """Each real map's YAML path in turn."""
    if request.param is None:
        pytest.skip(f"the shared maps are not in {maps_dir()}")
    path: Path = request.param
    return path


def _refuse(constant: str) -> None:
    raise ValueError(f"not strict JSON: {constant}")


def strict_json(path: Path) -> Any:
    """Parse a file as strict JSON: ``NaN``, ``Infinity`` and ``-Infinity`` are errors."""
    return json.loads(path.read_text(), parse_constant=_refuse)
