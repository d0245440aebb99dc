"""Maps and the navigation function (Fig. 7); saving figures."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.transforms import Affine2D, Transform

from qpshare.planning.grid import OccupancyGrid
from qpshare.planning.navigation import NavigationFunction

__all__ = [
    "draw_map",
    "draw_navigation_function",
    "navigation_figure",
    "save_figure",
    "world_extent",
]


def _grid_transform(ax: Axes, grid: OccupancyGrid) -> Transform:
    x, y, yaw = grid.origin
    return Affine2D().rotate(yaw).translate(x, y) + ax.transData


def world_extent(grid: OccupancyGrid) -> tuple[float, float, float, float]:
    """Axis-aligned world bounding box (x_min, x_max, y_min, y_max) of the grid [m]."""
    w, h = grid.size
    corners = grid.grid_to_world(np.array([[0, 0], [w, 0], [0, h], [w, h]]) / grid.resolution)
    return (
        float(corners[:, 0].min()),
        float(corners[:, 0].max()),
        float(corners[:, 1].min()),
        float(corners[:, 1].max()),
    )


def draw_map(ax: Axes, grid: OccupancyGrid) -> None:
    """Draw a grid: occupied black, unknown grey, free white, in world coordinates.

    Args:
        ax: Target axes.
        grid: The map.
    """
    img = np.ones((*grid.shape, 3))
    img[grid.unknown] = 0.8
    img[grid.occupied] = 0.0
    w, h = grid.size
    im = ax.imshow(img, origin="lower", extent=(0, w, 0, h), interpolation="nearest", zorder=0)
    im.set_transform(_grid_transform(ax, grid))
    x0, x1, y0, y1 = world_extent(grid)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def draw_navigation_function(
    ax: Axes, nav: NavigationFunction, *, levels: int = 25, seeds_per_side: int = 28
) -> None:
    """Draw contour lines of φ and short streamlines of −∇φ over the reachable part of the map.

    Each streamline is the path :meth:`NavigationFunction.descend` takes from a seed on a
    lattice, cut to the lattice spacing, with an arrow at its end.

    Args:
        ax: Target axes (draw the map first).
        nav: The navigation function.
        levels: Number of contour levels.
        seeds_per_side: Streamline seeds along the longer side of the map.
    """
    grid = nav.grid
    w, h = grid.size
    res = grid.resolution
    margin = np.where(nav.blocked & ~grid.occupied, 1.0, np.nan)
    im = ax.imshow(
        margin,
        origin="lower",
        extent=(0, w, 0, h),
        cmap="Greys",
        vmin=0,
        vmax=6,
        alpha=0.5,
        interpolation="nearest",
        zorder=0.5,
    )
    im.set_transform(_grid_transform(ax, grid))
    phi = np.where(nav.reachable, nav.values, np.nan)
    cs = ax.contour(
        (np.arange(grid.shape[1]) + 0.5) * res,
        (np.arange(grid.shape[0]) + 0.5) * res,
        phi,
        levels=np.linspace(0.0, nav.max_reachable_value, levels),
        cmap="viridis",
        linewidths=0.8,
        zorder=1,
    )
    cs.set_transform(_grid_transform(ax, grid))
    spacing = max(w, h) / seeds_per_side
    gx, gy = np.meshgrid(np.arange(spacing / 2, w, spacing), np.arange(spacing / 2, h, spacing))
    seeds = grid.grid_to_world(np.stack([gx.ravel(), gy.ravel()], axis=-1) / res)
    seeds = seeds[nav.is_reachable(seeds)]
    steps = max(2, int(0.9 * spacing / (0.5 * res)))
    for seed in seeds:
        path = nav.descend(seed, max_steps=steps)
        if len(path) < 3:
            continue
        ax.plot(path[:, 0], path[:, 1], color="tab:blue", linewidth=0.7, zorder=2)
        ax.annotate(
            "",
            xy=path[-1],
            xytext=path[-2],
            zorder=2,
            arrowprops={"arrowstyle": "-|>", "color": "tab:blue", "lw": 0.7, "mutation_scale": 8},
        )
    ax.plot(
        *nav.goal,
        marker="*",
        color="tab:red",
        markersize=14,
        zorder=3,
        linestyle="none",
        label="goal",
    )


def navigation_figure(nav: NavigationFunction, title: str | None = None) -> Figure:
    """Fig. 7 of the paper: the map, contours of φ, streamlines of −∇φ and the goal.

    Args:
        nav: The navigation function.
        title: Figure title.

    Returns:
        The figure.
    """
    grid = nav.grid
    w, h = grid.size
    scale = 7.0 / max(w, h)
    fig, ax = plt.subplots(figsize=(max(4.0, w * scale) + 1.0, max(3.0, h * scale) + 0.6))
    draw_map(ax, grid)
    draw_navigation_function(ax, nav)
    ax.legend(loc="upper right")
    ax.set_title(title or f"Navigation function to goal ({nav.goal[0]:.2f}, {nav.goal[1]:.2f})")
    fig.tight_layout()
    return fig


def save_figure(fig: Figure, path: str | Path, dpi: int = 130) -> Path:
    """Save a figure, creating the folder, and close it.

    Args:
        fig: The figure.
        path: Output path; the format follows the suffix.
        dpi: Resolution [dots per inch].

    Returns:
        The path written.
    """
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out
