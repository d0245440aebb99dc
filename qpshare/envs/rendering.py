"""Frames of the environment, drawn by the drive's renderer (pygame is imported only here)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pygame
from numpy.typing import NDArray

from qpshare.apps.drive.render import Layers, Renderer, headless
from qpshare.sim.scenarios import Scenario
from qpshare.sim.simulator import Simulator

__all__ = ["FRAME_SIZE", "EnvView", "draw_env"]

FRAME_SIZE = (960, 540)


@dataclass(frozen=True)
class EnvView:
    """What a frame of the environment shows.

    Attributes:
        render_mode: ``"human"`` or ``"rgb_array"``.
        sim: The environment's simulator.
        scenario: Its scenario.
        safety_filter: Whether the coordinator filters the actions.
        coordinator_name: The coordinator's name.
        fps: Frames per second of the human window.
    """

    render_mode: str
    sim: Simulator
    scenario: Scenario
    safety_filter: bool
    coordinator_name: str
    fps: int


def draw_env(
    env: EnvView, renderer: Any, window: Any, clock: Any
) -> tuple[NDArray[np.uint8] | None, Any, Any, Any]:
    """Draw the environment's state once.

    Args:
        env: What to draw.
        renderer: The renderer of the last frame, or None.
        window: The human window of the last frame, or None.
        clock: The human window's clock, or None.

    Returns:
        The RGB frame (height, width, 3) for ``rgb_array`` (None for ``human``), and the
        renderer, window and clock to keep for the next frame.
    """
    human = env.render_mode == "human"
    if not human:
        headless()
    if renderer is None:
        pygame.display.init()
        renderer = Renderer(env.scenario.grid, FRAME_SIZE)
    lines = [f"filter: {'on' if env.safety_filter else 'off'}"]
    kwargs: dict[str, Any] = {
        "coordinator": env.coordinator_name,
        "lines": lines,
        "layers": Layers(help=False),
    }
    if not human:
        return renderer.frame(env.sim, **kwargs), renderer, window, clock
    if window is None:
        window = pygame.display.set_mode(renderer.size)
        pygame.display.set_caption(f"qpshare/SharedControl-v0: {env.scenario.name}")
        clock = pygame.time.Clock()
    pygame.event.pump()
    renderer.draw(window, env.sim, **kwargs)
    pygame.display.flip()
    clock.tick(env.fps)
    return None, renderer, window, clock
