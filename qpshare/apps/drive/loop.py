"""The drive loops: live in a window at the scenario's tick, or replayed headless from events.

Live, wall time paces the simulation: every frame runs the ticks that the time since the start,
less the time paused, calls for (at most :data:`MAX_CATCH_UP` per frame: a slow machine slows
the drive rather than skipping).  Replayed, simulated time alone drives the loop: an event
takes effect before the first tick at or after its time, and a clicked goal's navigation
function is built at once, so the same events give the same trajectory.
"""

from __future__ import annotations

import textwrap
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import pygame

from .events import Event
from .recorder import write_session
from .render import Layers, Renderer, headless
from .session import DriveSession
from .source import FileSource, LiveSource

__all__ = ["HELP", "DriveResult", "drive", "run_live", "run_replay"]

MAX_CATCH_UP = 5
ZOOM_STEP = 1.5
HELP = (
    "arrows / WASD or a controller: stick",
    "left click: goal   right click: clear goal",
    "c or 1-9: coordinator   space: pause   n: step",
    "l laser  r returns  p φ  v inset  h help",
    "+ / -: zoom in and out (the view follows the chair)",
    "Esc / q: stop at once",
)


@dataclass
class DriveResult:
    """What a drive wrote.

    Attributes:
        session: The finished session.
        paths: Files written, by name (events, trajectory, summary, frame).
    """

    session: DriveSession
    paths: dict[str, Path] = field(default_factory=dict)


def run_replay(session: DriveSession, events: Sequence[Event], until: float | None = None) -> None:
    """Replay events headless until a quit event or ``until`` [s] (the scenario's duration)."""
    source = FileSource(events)
    limit = session.scenario.duration if until is None else until
    while session.time < limit - 1e-9:
        for event in source.due(session.time):
            session.handle(event)
        if session.quit:
            return
        session.tick()


def _panel_lines(session: DriveSession, controllers: Sequence[str]) -> list[str]:
    sim = session.sim
    f, left = session.user.stick
    lines = [f"stick: forward {f:+.2f}, left {left:+.2f}"]
    if session.pending is not None:
        lines.append(session.pending.progress())
    elif session.nav is not None:
        phi = float(session.nav.value(sim.q))
        lines.append(f"goal ({session.nav.goal[0]:.2f}, {session.nav.goal[1]:.2f}), φ {phi:.2f} m")
    else:
        lines.append("no goal: left click on the map")
    lines.append(f"clearance {session.clearance:.2f} m, collisions {session.collisions}")
    if controllers:
        lines.append(f"controller: {controllers[0][:28]}")
    if session.message:
        lines += textwrap.wrap(session.message, 40)[:3]
    return lines


def draw_session(
    renderer: Renderer,
    surface: pygame.Surface,
    session: DriveSession,
    layers: Layers,
    controllers: Sequence[str] = (),
    paused: bool = False,
) -> None:
    """Draw a session's state (the window's picture)."""
    lines = _panel_lines(session, controllers)
    if paused:
        lines.insert(0, "PAUSED (space: run, n: one tick)")
    renderer.draw(
        surface,
        session.sim,
        coordinator=f"{session.coordinator_name}  "
        f"({session.names.index(session.coordinator_name) + 1}/{len(session.names)})",
        lines=lines,
        pending_goal=None if session.pending is None else session.pending.goal,
        layers=layers,
        help_lines=HELP,
        trail=session.trail,
    )


def run_live(
    session: DriveSession,
    renderer: Renderer,
    *,
    dead_zone: float = 0.15,
    fps: int = 60,
) -> None:
    """Drive in a window until the window closes or a quit key is pressed."""
    screen = pygame.display.set_mode(renderer.size)
    pygame.display.set_caption(f"qpshare drive: {session.scenario.name}")
    source = LiveSource(renderer, dead_zone)
    layers = Layers()
    clock = pygame.time.Clock()
    dt = session.sim.dt
    paused = False
    origin = time.perf_counter() - session.time
    while True:
        events, actions = source.poll()
        for event in events:
            session.handle(event)
        step = False
        for action in actions:
            if action == "pause":
                paused = not paused
                origin = time.perf_counter() - session.time
            elif action == "step":
                step = paused
            elif action.startswith("layer:"):
                layers.toggle(action.removeprefix("layer:"))
            elif action.startswith("zoom:"):
                factor = ZOOM_STEP if action == "zoom:in" else 1.0 / ZOOM_STEP
                renderer.set_zoom(renderer.zoom * factor, session.sim.q)
        if session.quit:
            break
        session.poll()
        if paused:
            if step:
                session.tick()
        else:
            target = time.perf_counter() - origin
            for _ in range(MAX_CATCH_UP):
                if session.time + dt > target + 1e-9:
                    break
                session.tick()
            else:
                origin = time.perf_counter() - session.time
        draw_session(renderer, screen, session, layers, source.controllers, paused)
        pygame.display.flip()
        clock.tick(fps)


def drive(
    target: str | None = None,
    *,
    coordinator: str | None = None,
    events: Sequence[Event] | None = None,
    out: str | Path = "runs/drive",
    size: tuple[int, int] = (1200, 700),
    dead_zone: float = 0.15,
    until: float | None = None,
) -> DriveResult:
    """Drive a scenario or map, live in a window or replayed headless, and record it.

    Args:
        target: Scenario or map (see :func:`~qpshare.apps.drive.target.open_target`).
        coordinator: Coordinator to start with.
        events: Replay these events headless (SDL's dummy video driver) instead of a window.
        out: Folder for ``events.yaml``, ``trajectory.csv``, ``summary.json`` and the last
            frame ``frame.png``.
        size: Window size [px].
        dead_zone: Dead zone of a controller's stick, in [0, 1).
        until: End of a replay without a quit event [s]; the scenario's duration by default.

    Returns:
        The session and the files written.
    """
    from .target import open_target

    if not 0.0 <= dead_zone < 1.0:
        raise ValueError(f"dead zone: expected a value in [0, 1), got {dead_zone}")
    scenario = open_target(target)
    if events is not None:
        headless()
    pygame.display.init()
    pygame.font.init()
    try:
        session = DriveSession(scenario, coordinator, background=events is None)
        renderer = Renderer(scenario.grid, size)
        if renderer.map_px[1] < size[1] - 1:  # a wide map: no empty band below it
            renderer = Renderer(scenario.grid, (size[0], max(560, renderer.map_px[1])))
        if events is None:
            run_live(session, renderer, dead_zone=dead_zone)
        else:
            run_replay(session, events, until)
        paths = write_session(session, out)
        surface = pygame.Surface(renderer.size)
        draw_session(renderer, surface, session, Layers(help=False))
        paths["frame"] = Path(out) / "frame.png"
        pygame.image.save(surface, str(paths["frame"]))
    finally:
        pygame.quit()
    return DriveResult(session, paths)
