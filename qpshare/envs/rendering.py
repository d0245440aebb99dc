"""Frames of the environment, drawn by the drive's renderer (pygame is imported only here)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pygame
from numpy.typing import NDArray

from qpshare.apps.drive.render import Layers, Renderer, headless

if TYPE_CHECKING:
    from qpshare.envs.shared_control import SharedControlEnv

__all__ = ["FRAME_SIZE", "draw_env"]

FRAME_SIZE = (960, 540)


def draw_env(
    env: SharedControlEnv, renderer: Any, window: Any, clock: Any
) -> tuple[NDArray[np.uint8] | None, Any, Any, Any]:
    """Draw the environment's state once.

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
    clock.tick(env.metadata["render_fps"])
    return None, renderer, window, clock
