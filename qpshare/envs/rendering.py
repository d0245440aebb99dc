"""Frames of the environment, drawn by the drive's renderer (pygame is imported only here)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pygame
from numpy.typing import NDArray

from qpshare.apps.drive.render import Layers, Renderer, headless
from qpshare.planning.grid import OccupancyGrid
from qpshare.sim.simulator import Simulator

__all__ = ["FRAME_SIZE", "EnvView", "draw_env"]

FRAME_SIZE = (960, 540)


@dataclass
class EnvView:
    """How an environment is drawn, and what it keeps between frames.

    Attributes:
        grid: The map.
        human: Show the frames in a window rather than return them.
        coordinator: Label of the coordinator (and whether it filters).
        fps: Frames per second of the window.
        title: Window title.
    """

    grid: OccupancyGrid
    human: bool
    coordinator: str
    fps: int
    title: str
    renderer: Any = None
    window: Any = None
    clock: Any = None


def draw_env(view: EnvView, sim: Simulator) -> NDArray[np.uint8] | None:
    """Draw the simulator once: the RGB frame (height, width, 3), or None shown in the window."""
    if not view.human:
        headless()
    if view.renderer is None:
        pygame.display.init()
        view.renderer = Renderer(view.grid, FRAME_SIZE)
    kwargs: dict[str, Any] = {"coordinator": view.coordinator, "layers": Layers(help=False)}
    if not view.human:
        frame: NDArray[np.uint8] = view.renderer.frame(sim, **kwargs)
        return frame
    if view.window is None:
        view.window = pygame.display.set_mode(view.renderer.size)
        pygame.display.set_caption(f"qpshare/SharedControl-v0: {view.title}")
        view.clock = pygame.time.Clock()
    pygame.event.pump()
    view.renderer.draw(view.window, sim, **kwargs)
    pygame.display.flip()
    view.clock.tick(view.fps)
    return None
