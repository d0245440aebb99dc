"""``qpshare drive``: drive a scenario's chair yourself, live or replayed from an events file.

The modules, one job each: :mod:`.events` (events and the events file), :mod:`.source`
(keyboard, controller and file sources), :mod:`.session` (the events applied to the simulator,
tick by tick), :mod:`.navbuild` (φ of a clicked goal in a background thread), :mod:`.render`
(the pygame picture), :mod:`.recorder` (what a drive writes), :mod:`.loop` (the live and replay
loops) and :mod:`.target` (a scenario or a bare map).  pygame is needed by the picture, the
sources and the loops, not by the session.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from qpshare._exports import lazy_exports

_NAMES = {
    "DriveResult": ".loop",
    "DriveSession": ".session",
    "Event": ".events",
    "EventsError": ".events",
    "Layers": ".render",
    "Renderer": ".render",
    "drive": ".loop",
    "load_events": ".events",
    "open_target": ".target",
    "run_replay": ".loop",
    "save_events": ".events",
    "write_session": ".recorder",
}

__all__ = [
    "DriveResult",
    "DriveSession",
    "Event",
    "EventsError",
    "Layers",
    "Renderer",
    "drive",
    "load_events",
    "open_target",
    "run_replay",
    "save_events",
    "write_session",
]

__getattr__, __dir__ = lazy_exports(__name__, _NAMES)

if TYPE_CHECKING:
    from .events import Event, EventsError, load_events, save_events
    from .loop import DriveResult, drive, run_replay
    from .recorder import write_session
    from .render import Layers, Renderer
    from .session import DriveSession
    from .target import open_target
