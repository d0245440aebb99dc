"""Drawing a simulator's state with pygame: the map, the chair, its sensing, its commands.

The picture: the map (free white, occupied black, unknown grey), φ's contours every
:attr:`Renderer.contour_step` metres, the laser's beams and returns, the returns whose obstacle
rows are active (orange), the chair's disc around q with its heading, the stick's u_h (black)
and the commanded u (green) as arrows from q, the goal; a side panel with the velocity plane of
Figs. 3–5 (shaded: the velocities U_φ and the active U_g exclude, with the coordinator's
barrier offsets; u_φ blue, u_h black, u green) and the state in words.  The same
:class:`Renderer` draws the drive window and the Gymnasium environment's ``rgb_array`` frames.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pygame
from numpy.typing import NDArray

from qpshare.control.constraints import DEFAULT_C_MIN, ObstacleConstraint
from qpshare.planning.grid import OccupancyGrid
from qpshare.planning.navigation import NavigationFunction
from qpshare.sim.simulator import Simulator

__all__ = ["Layers", "Renderer", "headless"]

PANEL = 300
INSET = 260
SPAN = 1.1
ARROW_SCALE = 1.5
"""Length of a 1 m/s arrow on the map [m]."""

WHITE = (255, 255, 255)
BLACK = (20, 20, 20)
GREY = (150, 150, 150)
PANEL_BG = (235, 235, 240)
BLUE = (40, 90, 200)
RED = (200, 40, 40)
ORANGE = (245, 140, 0)
GREEN = (20, 150, 60)
LASER = (240, 170, 170)


def headless() -> None:
    """Use SDL's dummy video driver (no window), unless a driver is already chosen."""
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    os.environ.setdefault("SDL_AUDIODRIVER", "dummy")


@dataclass
class Layers:
    """Which layers are drawn (the drive's keys toggle them)."""

    laser: bool = True
    returns: bool = True
    contours: bool = True
    inset: bool = True
    help: bool = True

    def toggle(self, name: str) -> None:
        """Flip one layer."""
        setattr(self, name, not getattr(self, name))


def _map_image(grid: OccupancyGrid) -> NDArray[np.uint8]:
    img = np.full((*grid.shape, 3), 255, dtype=np.uint8)
    img[grid.unknown] = GREY
    img[grid.occupied] = BLACK
    return img


def _contour_image(nav: NavigationFunction, step: float) -> NDArray[np.uint8]:
    """RGBA (rows, cols, 4): the cells where φ crosses a multiple of ``step``, in blue."""
    phi = nav.values
    ok = nav.reachable
    band = np.where(ok, np.floor(phi / step), -1.0)
    edge = np.zeros(phi.shape, dtype=bool)
    edge[:, 1:] |= (band[:, 1:] != band[:, :-1]) & ok[:, 1:] & ok[:, :-1]
    edge[1:, :] |= (band[1:, :] != band[:-1, :]) & ok[1:, :] & ok[:-1, :]
    rgba = np.zeros((*phi.shape, 4), dtype=np.uint8)
    rgba[ok] = (*BLUE, 18)
    rgba[edge] = (*BLUE, 90)
    return rgba


def _obstacle_rows(sim: Simulator) -> ObstacleConstraint:
    """The obstacle rows of the simulator's coordinator (the paper's rows without one)."""
    c = sim.coordinator
    return ObstacleConstraint(
        sim.chair,
        float(getattr(c, "delta", 0.5)),
        float(getattr(c, "barrier_gain", 0.0)),
        float(getattr(c, "c_min", DEFAULT_C_MIN)),
    )


def _tint(colour: tuple[int, int, int], weight: float) -> tuple[int, int, int]:
    r, g, b = (round(255 * (1.0 - weight) + weight * v) for v in colour)
    return r, g, b


def _shift(p: tuple[int, int], by: tuple[int, int]) -> tuple[int, int]:
    return p[0] - by[0], p[1] - by[1]


def _clip(
    polygon: NDArray[np.float64], G: NDArray[np.float64], h: NDArray[np.float64]
) -> NDArray[np.float64]:
    """The convex polygon (k, 2) cut to ``G u <= h``, row by row (Sutherland–Hodgman)."""
    poly = polygon
    for g, b in zip(G, h, strict=True):
        if len(poly) == 0:
            break
        side = poly @ g - b
        out = []
        for i in range(len(poly)):
            j = (i + 1) % len(poly)
            if side[i] <= 0.0:
                out.append(poly[i])
            if (side[i] <= 0.0) != (side[j] <= 0.0):
                t = side[i] / (side[i] - side[j])
                out.append(poly[i] + t * (poly[j] - poly[i]))
        poly = np.array(out).reshape(-1, 2)
    return poly


class Renderer:
    """Draws a :class:`~qpshare.sim.simulator.Simulator` onto a pygame surface.

    Args:
        grid: The map (its grid frame is drawn axis-aligned; for a rotated map origin every
            world point is drawn in the grid's frame).
        size: Size of the whole picture (width, height) [px]; the map gets what the side panel
            of :data:`PANEL` px leaves.
        contour_step: Spacing of φ's contours [m].
    """

    def __init__(
        self, grid: OccupancyGrid, size: tuple[int, int] = (1200, 700), contour_step: float = 0.5
    ) -> None:
        if not pygame.font.get_init():
            pygame.font.init()
        self.grid = grid
        self.size = size
        self.contour_step = contour_step
        rows, cols = grid.shape
        self.base_scale = min((size[0] - PANEL) / cols, size[1] / rows)
        """Pixels per cell with the whole map in view."""
        self.scale = self.base_scale
        """Pixels per cell now."""
        self.zoom = 1.0
        self.view = (0.0, 0.0)
        """Grid coordinates (col, row) [cells] of the view's lower-left corner."""
        self.map_px = (max(1, round(cols * self.scale)), max(1, round(rows * self.scale)))
        img = np.ascontiguousarray(np.flipud(_map_image(grid)).transpose(1, 0, 2))
        self._cells = pygame.surfarray.make_surface(img)
        self._contours: tuple[int, pygame.Surface] | None = None
        self._scaled: dict[str, tuple[Any, pygame.Surface, tuple[int, int]]] = {}
        self.font = pygame.font.Font(None, 20)
        self.small = pygame.font.Font(None, 17)

    @property
    def px_per_m(self) -> float:
        """Pixels per metre now."""
        return self.scale / self.grid.resolution

    # ------------------------------------------------------------------ view

    def set_zoom(self, zoom: float, centre: Any = None) -> None:
        """Zoom in (1 shows the whole map, at most 16) around a world point [m]."""
        self.zoom = float(min(max(zoom, 1.0), 16.0))
        self.scale = self.base_scale * self.zoom
        self.follow(centre)

    def follow(self, point: Any) -> None:
        """Centre the view on a world point [m] as far as the map's edges allow."""
        if self.zoom == 1.0 or point is None:
            self.view = (0.0, 0.0)
            return
        rows, cols = self.grid.shape
        g = self.grid.world_to_grid(np.asarray(point, dtype=float))
        w, h = self.map_px[0] / self.scale, self.map_px[1] / self.scale
        self.view = (
            float(min(max(g[0] - w / 2, 0.0), cols - w)),
            float(min(max(g[1] - h / 2, 0.0), rows - h)),
        )

    def _blit_cells(self, surface: pygame.Surface, cells: pygame.Surface, key: str) -> None:
        """Blit the part in view of a one-pixel-per-cell picture of the map, scaled."""
        rows, cols = self.grid.shape
        vx, vy = self.view
        c0, r0 = math.floor(vx), math.floor(vy)
        c1 = min(cols, math.ceil(vx + self.map_px[0] / self.scale))
        r1 = min(rows, math.ceil(vy + self.map_px[1] / self.scale))
        state = (id(cells), c0, r0, c1, r1, self.scale)
        cached = self._scaled.get(key)
        if cached is None or cached[0] != state:
            sub = cells.subsurface((c0, rows - r1, c1 - c0, r1 - r0))
            size = (max(1, round((c1 - c0) * self.scale)), max(1, round((r1 - r0) * self.scale)))
            where = (round((c0 - vx) * self.scale), self.map_px[1] - round((r1 - vy) * self.scale))
            cached = (state, pygame.transform.scale(sub, size), where)
            self._scaled[key] = cached
        surface.blit(cached[1], cached[2])

    # ------------------------------------------------------------------ frames

    def to_screen(self, points: Any) -> NDArray[np.float64]:
        """Screen pixels (..., 2) of world points (..., 2) [m]."""
        g = self.grid.world_to_grid(points)
        out = np.empty_like(g)
        out[..., 0] = (g[..., 0] - self.view[0]) * self.scale
        out[..., 1] = self.map_px[1] - (g[..., 1] - self.view[1]) * self.scale
        return out

    def to_world(self, x: float, y: float) -> tuple[float, float] | None:
        """The world point [m] under a screen pixel, or None off the map."""
        if not (0 <= x < self.map_px[0] and 0 <= y < self.map_px[1]):
            return None
        g = np.array(
            [x / self.scale + self.view[0], (self.map_px[1] - y) / self.scale + self.view[1]]
        )
        w = self.grid.grid_to_world(g)
        return float(w[0]), float(w[1])

    def _pt(self, p: Any) -> tuple[int, int]:
        s = self.to_screen(np.asarray(p, dtype=float))
        return round(float(s[0])), round(float(s[1]))

    def _contour_surface(self, nav: NavigationFunction) -> pygame.Surface:
        if self._contours is None or self._contours[0] != id(nav):
            rgba = np.flipud(_contour_image(nav, self.contour_step)).transpose(1, 0, 2)
            surf = pygame.Surface(rgba.shape[:2], pygame.SRCALPHA)
            pygame.surfarray.blit_array(surf, np.ascontiguousarray(rgba[..., :3]))
            alpha = pygame.surfarray.pixels_alpha(surf)
            alpha[...] = rgba[..., 3]
            del alpha
            self._contours = (id(nav), surf)
        return self._contours[1]

    def _arrow(
        self, surface: pygame.Surface, a: tuple[int, int], b: tuple[int, int], colour: Any
    ) -> None:
        pygame.draw.line(surface, colour, a, b, 3)
        dx, dy = b[0] - a[0], b[1] - a[1]
        n = math.hypot(dx, dy)
        if n < 4:
            return
        ux, uy = dx / n, dy / n
        head = min(10.0, 0.4 * n)
        left = (b[0] - head * ux + 0.5 * head * uy, b[1] - head * uy - 0.5 * head * ux)
        right = (b[0] - head * ux - 0.5 * head * uy, b[1] - head * uy + 0.5 * head * ux)
        pygame.draw.polygon(surface, colour, [b, left, right])

    def draw(
        self,
        surface: pygame.Surface,
        sim: Simulator,
        *,
        coordinator: str = "",
        lines: Sequence[str] = (),
        pending_goal: tuple[float, float] | None = None,
        layers: Layers | None = None,
        help_lines: Sequence[str] = (),
        trail: Any = (),
    ) -> None:
        """Draw the simulator's current state.

        Args:
            surface: Target, at least :attr:`size`.
            sim: The simulator (after at least one tick its scan, tick and decision are shown).
            coordinator: Name of the coordinator, for the panel.
            lines: Extra lines of state for the panel.
            pending_goal: A goal whose φ is being built (drawn hollow).
            layers: Layers to draw; all by default.
            help_lines: Key help for the panel (drawn when the help layer is on).
            trail: Past positions of q (k, 2) [m] to draw as a line.
        """
        show = layers or Layers()
        surface.fill(PANEL_BG)
        if self.zoom > 1.0:
            self.follow(sim.q)
        surface.set_clip(pygame.Rect(0, 0, *self.map_px))
        self._blit_cells(surface, self._cells, "map")
        if sim.nav is not None and show.contours:
            self._blit_cells(surface, self._contour_surface(sim.nav), "contours")
        self._draw_objects(surface, sim)
        tick, scan = sim.last_tick, sim.last_scan
        if len(trail) > 1:
            pygame.draw.lines(surface, (60, 120, 200), False, self.to_screen(trail).tolist(), 2)
        if scan is not None and show.laser:
            origin = self._pt(scan.origin[:2])
            pts = self.to_screen(scan.points())
            for p in pts[::3]:
                pygame.draw.line(surface, LASER, origin, (round(p[0]), round(p[1])), 1)
        if scan is not None and show.returns:
            for p in self.to_screen(scan.points()):
                pygame.draw.circle(surface, RED, (round(p[0]), round(p[1])), 2)
        if tick is not None and show.returns and len(tick.obstacles):
            for p in self.to_screen(tick.obstacles):
                pygame.draw.circle(surface, RED, (round(p[0]), round(p[1])), 2)
            grad, clearance = _obstacle_rows(sim).active(tick)
            if len(grad):
                active = tick.q + grad * (clearance + sim.chair.radius)[:, None]
                for p in self.to_screen(active):
                    pygame.draw.circle(surface, ORANGE, (round(p[0]), round(p[1])), 4)
        goal = None if sim.nav is None else sim.nav.goal
        for g, width in ((goal, 0), (pending_goal, 2)):
            if g is not None:
                c = self._pt(g)
                pygame.draw.circle(surface, BLUE, c, 7, width)
                pygame.draw.circle(surface, WHITE, c, 2)
        self._draw_chair(surface, sim)
        surface.set_clip(None)
        self._draw_panel(surface, sim, coordinator, lines, show, help_lines)

    def _draw_objects(self, surface: pygame.Surface, sim: Simulator) -> None:
        snap = sim.world.snapshot(sim.time)
        for x, y, r in snap.circles:
            centre = self._pt((x, y))
            pygame.draw.circle(surface, (90, 60, 30), centre, max(2, round(r * self.px_per_m)))
        for poly in snap.polygons:
            pygame.draw.polygon(surface, (90, 60, 30), [self._pt(p) for p in poly])

    def _draw_chair(self, surface: pygame.Surface, sim: Simulator) -> None:
        q = sim.q
        x, y, th = sim.state.pose
        centre = self._pt(q)
        r = max(3, round(sim.chair.radius * self.px_per_m))
        pygame.draw.circle(surface, (120, 170, 230), centre, r)
        pygame.draw.circle(surface, BLACK, centre, r, 2)
        nose = self._pt(q + sim.chair.radius * np.array([math.cos(th), math.sin(th)]))
        pygame.draw.line(surface, BLACK, centre, nose, 3)
        pygame.draw.circle(surface, BLACK, self._pt((x, y)), 3)
        tick, decision = sim.last_tick, sim.last_decision
        if tick is not None and tick.u_h is not None:
            self._arrow(surface, centre, self._pt(q + ARROW_SCALE * tick.u_h), BLACK)
        if decision is not None:
            self._arrow(surface, centre, self._pt(q + ARROW_SCALE * decision.u), GREEN)

    def _draw_panel(
        self,
        surface: pygame.Surface,
        sim: Simulator,
        coordinator: str,
        lines: Sequence[str],
        show: Layers,
        help_lines: Sequence[str],
    ) -> None:
        x0 = self.size[0] - PANEL + 20
        y = 10
        if show.inset:
            self._draw_inset(surface, sim, (x0, y))
            y += INSET + 8
        decision = sim.last_decision
        mode = "—" if decision is None else decision.mode.value.replace("_", " ")
        v, w = sim.state.nu
        text = [
            f"t = {sim.time:6.2f} s",
            f"coordinator: {coordinator}",
            f"mode: {mode}",
            f"v = {v:+.2f} m/s   ω = {w:+.2f} rad/s",
            *lines,
        ]
        for line in text:
            surface.blit(self.font.render(line, True, BLACK), (x0, y))
            y += 20
        if show.help:
            y += 6
            for line in help_lines:
                surface.blit(self.small.render(line, True, (70, 70, 90)), (x0, y))
                y += 16

    def _draw_inset(self, surface: pygame.Surface, sim: Simulator, at: tuple[int, int]) -> None:
        """The velocity plane of Figs. 3–5 at the last tick, in the world frame."""
        n = INSET
        box = pygame.Rect(at[0], at[1], n, n)
        tick, decision = sim.last_tick, sim.last_decision
        k = n / (2 * SPAN)
        c = (at[0] + n // 2, at[1] + n // 2)

        def end(u: Any) -> tuple[int, int]:
            return round(c[0] + k * float(u[0])), round(c[1] - k * float(u[1]))

        square = np.array([[-SPAN, -SPAN], [SPAN, -SPAN], [SPAN, SPAN], [-SPAN, SPAN]])
        surf = pygame.Surface((n, n), pygame.SRCALPHA)
        surf.fill((*WHITE, 255))
        local = (at[0], at[1])
        if tick is not None:
            rows = _obstacle_rows(sim).rows(tick)
            if rows is not None:
                surf.fill((*_tint(RED, 0.3), 255))
                feasible = _clip(square, rows.G, rows.h)
                if len(feasible) >= 3:
                    pygame.draw.polygon(surf, WHITE, [_shift(end(p), local) for p in feasible])
            if tick.grad_phi is not None:
                excluded = _clip(square, -tick.grad_phi.reshape(1, 2), np.zeros(1))
                if len(excluded) >= 3:
                    layer = pygame.Surface((n, n), pygame.SRCALPHA)
                    pygame.draw.polygon(
                        layer, (*BLUE, 64), [_shift(end(p), local) for p in excluded]
                    )
                    surf.blit(layer, (0, 0))
        surface.blit(surf, at)
        pygame.draw.rect(surface, BLACK, box, 1)
        pygame.draw.line(surface, GREY, (at[0], c[1]), (at[0] + n, c[1]), 1)
        pygame.draw.line(surface, GREY, (c[0], at[1]), (c[0], at[1] + n), 1)
        if tick is not None:
            if tick.u_phi is not None:
                self._arrow(surface, c, end(tick.u_phi), BLUE)
            if tick.u_h is not None:
                self._arrow(surface, c, end(tick.u_h), BLACK)
        if decision is not None:
            self._arrow(surface, c, end(decision.u), GREEN)
        x = at[0] + 4
        for word, colour in (
            ("velocity plane:", BLACK),
            ("u_φ", BLUE),
            ("u_h", BLACK),
            ("u", GREEN),
            ("U_φ", BLUE),
            ("U_g excluded", RED),
        ):
            label = self.small.render(word, True, colour)
            surface.blit(label, (x, at[1] + n - 16))
            x += label.get_width() + 6

    def frame(self, sim: Simulator, **kwargs: Any) -> NDArray[np.uint8]:
        """The picture as an RGB array (height, width, 3), drawn off screen."""
        surface = pygame.Surface(self.size)
        self.draw(surface, sim, **kwargs)
        return np.ascontiguousarray(pygame.surfarray.array3d(surface).transpose(1, 0, 2))
