"""The recorded robot's geometry and limits, from a preset, a small YAML file or KEY=VALUE.

The robots of the classic CARMEN logs are Pioneer-class bases, smaller than the default chair,
and a replay with the chair's 0.35 m disc sees returns inside it that the real robot never
touched.  A geometry is a :class:`~qpshare.control.chair.ChairParams` (the keys of a scenario's
``robot`` section: ``radius``, ``d``, ``v_max``, ``omega_max``, ``a_max``, ``alpha_max``,
``laser_offset``) and, optionally, the laser's full mount (``laser_left`` [m], ``laser_yaw_deg``).

Written as ``--chair pioneer``, ``--chair robot.yaml``, ``--chair radius=0.3,d=0.1`` or
``--chair pioneer,v_max=0.5``; a YAML file may start from a preset with ``base: pioneer``.  The
laser's mount is the recording's own (a CARMEN log's ``PARAM robot_frontlaser_offset``, a bag's
TF) unless one of ``laser_offset``, ``laser_left`` or ``laser_yaw_deg`` is given explicitly.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import yaml

from qpshare.control.chair import ChairParams
from qpshare.errors import ScenarioError

__all__ = ["ROBOTS", "Geometry", "load_geometry", "parse_geometry"]

ROBOTS: dict[str, ChairParams] = {
    "chair": ChairParams(),
    "pioneer": ChairParams(
        radius=0.25,
        d=0.1,
        v_max=0.8,
        omega_max=1.5,
        a_max=0.5,
        alpha_max=2.0,
        laser_offset=0.0,
    ),
}
"""Presets: ``chair``, qpshare's default wheelchair; ``pioneer``, a Pioneer-class base (an
ActivMedia Pioneer 2-DX is 0.44 m long and 0.38 m wide, swing radius 0.26 m; an RWI B21r is a
0.52 m cylinder): a 0.25 m disc around q, q 0.1 m ahead of the axle (so the disc reaches
√(0.25² − 0.1²) = 0.23 m to either side of the axle, and J stays well conditioned), the laser
at the logged pose (the corrected logs say ``robot_frontlaser_offset 0``), the base's usual
speed and acceleration limits under a driver (0.8 m/s, 1.5 rad/s, 0.5 m/s², 2 rad/s²)."""

_CHAIR_KEYS = tuple(f.name for f in fields(ChairParams))
_MOUNT_KEYS = ("laser_offset", "laser_left", "laser_yaw_deg")
_KEYS = (*_CHAIR_KEYS, "laser_left", "laser_yaw_deg")


@dataclass(frozen=True)
class Geometry:
    """A robot for a replay.

    Attributes:
        chair: Its disc, d and limits.
        name: Where it came from (a preset name, a file, the options).
        mount: The laser's pose on the robot (ahead [m], left [m], yaw [rad]) when given
            explicitly; None to take the recording's.
    """

    chair: ChairParams
    name: str = "chair"
    mount: tuple[float, float, float] | None = None

    def as_dict(self) -> dict[str, Any]:
        """The geometry as plain values (for summary.json)."""
        out: dict[str, Any] = {"name": self.name}
        out.update({k: getattr(self.chair, k) for k in _CHAIR_KEYS})
        out["mount"] = None if self.mount is None else list(self.mount)
        return out


def _build(values: Mapping[str, Any], base: ChairParams, name: str, where: str) -> Geometry:
    kw: dict[str, float] = {}
    for key, value in values.items():
        if key not in _KEYS:
            raise ScenarioError(f"{where}: field '{key}': unknown (expected one of {list(_KEYS)})")
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        if not ok or not math.isfinite(float(value)):
            raise ScenarioError(f"{where}: field '{key}': expected a finite number, got {value!r}")
        kw[key] = float(value)
    left = kw.pop("laser_left", None)
    yaw = kw.pop("laser_yaw_deg", None)
    try:
        chair = replace(base, **kw)
    except ValueError as exc:
        raise ScenarioError(f"{where}: {exc}") from None
    explicit = any(k in values for k in _MOUNT_KEYS)
    mount = (chair.laser_offset, left or 0.0, math.radians(yaw or 0.0)) if explicit else None
    return Geometry(chair, name, mount)


def _preset(name: str, where: str) -> ChairParams:
    if name not in ROBOTS:
        raise ScenarioError(f"{where}: unknown robot '{name}' (presets: {sorted(ROBOTS)})")
    return ROBOTS[name]


def load_geometry(path: str | Path) -> Geometry:
    """A geometry from a YAML mapping of the keys above (``base: PRESET`` to start from one).

    Args:
        path: The file.

    Returns:
        The geometry.

    Raises:
        ScenarioError: The file is missing or malformed, or a key is unknown or invalid.
    """
    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ScenarioError(f"{p}: cannot read the robot geometry ({exc})") from None
    if not isinstance(data, dict):
        raise ScenarioError(f"{p}: expected a mapping of robot fields, got {data!r}")
    data = dict(data.get("robot", data)) if isinstance(data.get("robot"), dict) else dict(data)
    base_name = data.pop("base", "chair")
    base = _preset(str(base_name), str(p))
    return _build(data, base, str(p), str(p))


def parse_geometry(spec: str | Mapping[str, Any] | Geometry | ChairParams | None) -> Geometry:
    """A geometry from what a user writes after ``--chair``, or from values.

    Args:
        spec: None (the default chair); a preset name; a YAML file; ``KEY=VALUE,...``,
            optionally after a preset name (``pioneer,v_max=0.5``); a mapping of the keys; a
            ChairParams or a Geometry (returned as they are, a ChairParams without a mount).

    Returns:
        The geometry.

    Raises:
        ScenarioError: An unknown preset or key, a value that is not a number, or values the
            chair rejects.
    """
    if spec is None:
        return Geometry(ROBOTS["chair"], "chair")
    if isinstance(spec, Geometry):
        return spec
    if isinstance(spec, ChairParams):
        return Geometry(spec, "given")
    if isinstance(spec, Mapping):
        values = dict(spec)
        base = _preset(str(values.pop("base", "chair")), "--chair")
        return _build(values, base, "options", "--chair")
    text = spec.strip()
    if text.endswith((".yaml", ".yml")) or (Path(text).is_file() and "=" not in text):
        return load_geometry(text)
    parts = [t.strip() for t in text.split(",") if t.strip()]
    base_name = "chair"
    if parts and "=" not in parts[0]:
        base_name = parts.pop(0)
    given: dict[str, Any] = {}
    for part in parts:
        key, eq, value = part.partition("=")
        if not eq:
            raise ScenarioError(f"--chair: '{part}' is not KEY=VALUE")
        try:
            given[key.strip()] = float(value)
        except ValueError:
            raise ScenarioError(
                f"--chair: field '{key.strip()}': expected a number, got {value!r}"
            ) from None
    name = base_name if not given else f"{base_name}, " + ", ".join(parts)
    return _build(given, _preset(base_name, "--chair"), name, "--chair")
