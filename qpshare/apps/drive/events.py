"""What the person at the stick does: events, the events file, and the stick they add up to.

An event is one of ``{t: 0.0, press: up}``, ``{t: 3.0, release: up}``, ``{t: 3.5, click: [x, y]}``
(a left click at a world point [m]: set the goal), ``{t: 4.0, clear: true}`` (a right click: clear
the goal), ``{t: 5.0, stick: [forward, left]}`` (a game controller's stick after the dead zone) and
``{t: 30.0, quit: true}``; keys by their pygame name, times in simulated seconds.  This module
knows no pygame: the live source in :mod:`qpshare.apps.drive.source` turns pygame's events into
these.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from qpshare.errors import QPShareError

__all__ = [
    "KIND_KEYS",
    "STICK_KEYS",
    "Event",
    "EventsError",
    "StickState",
    "apply_dead_zone",
    "load_events",
    "save_events",
]

KIND_KEYS = ("press", "release", "click", "clear", "stick", "quit")
"""The keys that say what an event is; each event has ``t`` and exactly one of them."""

STICK_KEYS: dict[str, tuple[int, int]] = {
    "up": (0, 1),
    "w": (0, 1),
    "down": (0, -1),
    "s": (0, -1),
    "left": (1, 1),
    "a": (1, 1),
    "right": (1, -1),
    "d": (1, -1),
}
"""Stick keys by pygame name: (axis, sign), axis 0 forward and 1 left."""


class EventsError(QPShareError, ValueError):
    """An events file is missing, not YAML, or holds a malformed event."""


@dataclass(frozen=True)
class Event:
    """One thing the person did.

    Attributes:
        t: Simulated time at which it takes effect [s].
        kind: One of :data:`KIND_KEYS`.
        key: Key name for ``press`` and ``release``.
        point: World point (x, y) [m] of a ``click``.
        stick: (forward, left) in [-1, 1]² of a ``stick`` event.
        clicked: For a recorded click, when it was clicked [s] (the goal took effect at ``t``,
            once its navigation function was built).
    """

    t: float
    kind: str
    key: str = ""
    point: tuple[float, float] = (0.0, 0.0)
    stick: tuple[float, float] = (0.0, 0.0)
    clicked: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """The event as it is written to an events file."""
        out: dict[str, Any] = {"t": round(self.t, 9)}
        if self.kind in ("press", "release"):
            out[self.kind] = self.key
        elif self.kind == "click":
            out["click"] = [float(self.point[0]), float(self.point[1])]
            if self.clicked is not None:
                out["clicked"] = round(self.clicked, 9)
        elif self.kind == "stick":
            out["stick"] = [float(self.stick[0]), float(self.stick[1])]
        else:
            out[self.kind] = True
        return out


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise EventsError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def _pair(value: Any, where: str) -> tuple[float, float]:
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise EventsError(f"{where}: expected [x, y], got {value!r}")
    return _number(value[0], where), _number(value[1], where)


def parse_event(item: Any, where: str) -> Event:
    """One event from its mapping.

    Args:
        item: The mapping, e.g. ``{"t": 0.0, "press": "up"}``.
        where: Where it comes from, for messages.

    Returns:
        The event.

    Raises:
        EventsError: It is not a mapping with ``t`` and exactly one kind, or a value is invalid.
    """
    if not isinstance(item, dict):
        raise EventsError(f"{where}: expected a mapping like {{t: 0.0, press: up}}, got {item!r}")
    unknown = set(item) - {"t", "clicked", *KIND_KEYS}
    if unknown:
        raise EventsError(
            f"{where}: unknown field(s) {sorted(unknown)}; expected t and one of {list(KIND_KEYS)}"
        )
    kinds = [k for k in KIND_KEYS if k in item]
    if "t" not in item or len(kinds) != 1:
        raise EventsError(f"{where}: expected t and exactly one of {list(KIND_KEYS)}, got {item!r}")
    t = _number(item["t"], f"{where}: t")
    if t < 0.0:
        raise EventsError(f"{where}: t: expected a time >= 0 s, got {t}")
    kind = kinds[0]
    value = item[kind]
    if kind in ("press", "release"):
        if not isinstance(value, str) or not value:
            raise EventsError(f"{where}: {kind}: expected a pygame key name, got {value!r}")
        return Event(t, kind, key=value)
    if kind == "click":
        clicked = item.get("clicked")
        return Event(
            t,
            kind,
            point=_pair(value, f"{where}: click"),
            clicked=None if clicked is None else _number(clicked, f"{where}: clicked"),
        )
    if kind == "stick":
        f, left = _pair(value, f"{where}: stick")
        if abs(f) > 1.0 or abs(left) > 1.0:
            raise EventsError(f"{where}: stick: expected values in [-1, 1], got {value!r}")
        return Event(t, kind, stick=(f, left))
    if value is not True:
        raise EventsError(f"{where}: {kind}: expected true, got {value!r}")
    return Event(t, kind)


def load_events(path: str | Path) -> list[Event]:
    """Read an events file, sorted by time (ties keep their order in the file).

    Raises:
        EventsError: The file is missing, not YAML, not a list, or an event is malformed.
    """
    p = Path(path)
    if not p.is_file():
        raise EventsError(f"{p}: events file not found")
    try:
        data = yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        raise EventsError(f"{p}: not valid YAML: {exc}") from exc
    if data is None:
        data = []
    if not isinstance(data, list):
        raise EventsError(f"{p}: expected a list of events, got {type(data).__name__}")
    events = [parse_event(item, f"{p}: event {i}") for i, item in enumerate(data)]
    return sorted(events, key=lambda e: e.t)


def save_events(events: Iterable[Event], path: str | Path) -> Path:
    """Write events as an events file that :func:`load_events` reads back."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(yaml.safe_dump([e.to_dict() for e in events], sort_keys=False))
    return out


def apply_dead_zone(forward: float, left: float, dead_zone: float) -> tuple[float, float]:
    """A radial dead zone, as real chair joysticks have, rescaled so full deflection stays 1.

    Args:
        forward: Raw forward deflection in [-1, 1].
        left: Raw left deflection in [-1, 1].
        dead_zone: Radius of the dead zone in [0, 1).

    Returns:
        (forward, left): zero inside the dead zone, else the deflection with its magnitude
        mapped from [dead_zone, 1] onto [0, 1] and clipped to the unit square.
    """
    if not 0.0 <= dead_zone < 1.0:
        raise ValueError(f"dead_zone: expected a value in [0, 1), got {dead_zone}")
    r = math.hypot(forward, left)
    if r <= dead_zone:
        return 0.0, 0.0
    scale = min(1.0, (r - dead_zone) / (1.0 - dead_zone)) / r
    return (
        min(max(forward * scale, -1.0), 1.0),
        min(max(left * scale, -1.0), 1.0),
    )


@dataclass
class StickState:
    """The stick that the held keys and the controller add up to.

    Held stick keys win over the controller: each axis is the sum of its held keys' signs,
    clipped to [-1, 1]; with no stick key held, the controller's last deflection counts.
    """

    held: set[str] = field(default_factory=set)
    controller: tuple[float, float] = (0.0, 0.0)

    def apply(self, event: Event) -> None:
        """Take a press, release or stick event into account (others are ignored)."""
        if event.kind == "press":
            self.held.add(event.key)
        elif event.kind == "release":
            self.held.discard(event.key)
        elif event.kind == "stick":
            self.controller = event.stick

    def value(self) -> tuple[float, float]:
        """(forward, left) in [-1, 1]²."""
        axes = [0, 0]
        keys = [k for k in self.held if k in STICK_KEYS]
        if not keys:
            return self.controller
        for k in keys:
            axis, sign = STICK_KEYS[k]
            axes[axis] += sign
        return float(min(max(axes[0], -1), 1)), float(min(max(axes[1], -1), 1))


def due(events: Sequence[Event], start: int, time: float) -> int:
    """Index one past the last event due at ``time`` (``t <= time`` within 1 ns), from ``start``."""
    i = start
    while i < len(events) and events[i].t <= time + 1e-9:
        i += 1
    return i
