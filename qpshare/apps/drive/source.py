"""Where a drive's events come from: pygame's keyboard, mouse and controllers, or an events file.

:class:`LiveSource` turns pygame's events into :class:`~qpshare.apps.drive.events.Event` s for
the session and into window actions (pause, step, layers) for the loop; a game controller's
left stick becomes ``stick`` events after the dead zone.  :class:`FileSource` hands out an
events file's events as simulated time reaches them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import pygame

from .events import Event, apply_dead_zone, due
from .render import Renderer

__all__ = ["LAYER_KEYS", "QUIT_KEYS", "WINDOW_KEYS", "FileSource", "LiveSource"]

LAYER_KEYS = {"l": "laser", "r": "returns", "p": "contours", "v": "inset", "h": "help"}
"""Keys that toggle a layer of the picture."""

WINDOW_KEYS = {
    "space": "pause",
    "n": "step",
    "=": "zoom:in",
    "[+]": "zoom:in",
    "-": "zoom:out",
    "[-]": "zoom:out",
    **{k: f"layer:{v}" for k, v in LAYER_KEYS.items()},
}
"""Keys the window handles itself (they do not change the simulation)."""

QUIT_KEYS = ("escape", "q")
"""Keys that stop the drive at once."""


@dataclass
class FileSource:
    """An events file's events, handed out as simulated time reaches them."""

    events: Sequence[Event]
    _next: int = 0

    def due(self, time: float) -> list[Event]:
        """The events not yet handed out with ``t <= time`` [s]."""
        end = due(self.events, self._next, time)
        out = list(self.events[self._next : end])
        self._next = end
        return out


@dataclass
class LiveSource:
    """pygame's input as events for the session and actions for the window.

    Attributes:
        renderer: Maps clicked pixels to world points.
        dead_zone: Radial dead zone of a controller's stick, in [0, 1).
        threshold: Smallest change of the controller's stick that makes a new event.
    """

    renderer: Renderer
    dead_zone: float = 0.15
    threshold: float = 0.02
    _pads: dict[int, pygame.joystick.JoystickType] = field(default_factory=dict)
    _last: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        pygame.joystick.init()
        for i in range(pygame.joystick.get_count()):
            pad = pygame.joystick.Joystick(i)
            self._pads[pad.get_instance_id()] = pad

    @property
    def controllers(self) -> list[str]:
        """Names of the game controllers seen."""
        return [pad.get_name() for pad in self._pads.values()]

    def poll(self) -> tuple[list[Event], list[str]]:
        """Drain pygame's queue.

        Returns:
            The session's events (times 0: the session stamps them) and the window's actions
            (values of :data:`WINDOW_KEYS`).
        """
        events: list[Event] = []
        actions: list[str] = []
        for ev in pygame.event.get():
            if ev.type == pygame.QUIT:
                events.append(Event(0.0, "quit"))
            elif ev.type in (pygame.KEYDOWN, pygame.KEYUP):
                name = pygame.key.name(ev.key)
                if name in WINDOW_KEYS:
                    if ev.type == pygame.KEYDOWN:
                        actions.append(WINDOW_KEYS[name])
                elif ev.type == pygame.KEYDOWN and name in QUIT_KEYS:
                    events.append(Event(0.0, "quit"))
                else:
                    kind = "press" if ev.type == pygame.KEYDOWN else "release"
                    events.append(Event(0.0, kind, key=name))
            elif ev.type == pygame.MOUSEBUTTONDOWN and ev.button in (1, 3):
                point = self.renderer.to_world(*ev.pos)
                if point is not None:
                    events.append(
                        Event(0.0, "click", point=point) if ev.button == 1 else Event(0.0, "clear")
                    )
            elif ev.type == pygame.JOYDEVICEADDED:
                pad = pygame.joystick.Joystick(ev.device_index)
                self._pads[pad.get_instance_id()] = pad
            elif ev.type == pygame.JOYDEVICEREMOVED:
                self._pads.pop(ev.instance_id, None)
        stick = self._controller()
        if max(abs(stick[0] - self._last[0]), abs(stick[1] - self._last[1])) > self.threshold or (
            stick == (0.0, 0.0) and self._last != stick
        ):
            self._last = stick
            events.append(Event(0.0, "stick", stick=stick))
        return events, actions

    def _controller(self) -> tuple[float, float]:
        """The first controller's left stick: (forward, left) after the dead zone."""
        for pad in self._pads.values():
            if pad.get_numaxes() >= 2:
                # pygame's axis 0 grows to the right and axis 1 downwards
                return apply_dead_zone(-pad.get_axis(1), -pad.get_axis(0), self.dead_zone)
        return (0.0, 0.0)
