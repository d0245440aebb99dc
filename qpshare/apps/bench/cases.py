"""Random inputs for the benchmarks and the tests: grids, ticks and 2-D QPs."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from qpshare.control.chair import ChairParams
from qpshare.control.tick import Tick
from qpshare.planning.grid import OccupancyGrid

__all__ = ["random_problem", "random_rect_grid", "random_tick"]


def random_rect_grid(
    size: int, rng: np.random.Generator, n_rects: int | None = None, resolution: float = 0.05
) -> OccupancyGrid:
    """A square grid with random axis-aligned rectangular obstacles and a wall around it.

    Args:
        size: Cells per side.
        rng: Random generator.
        n_rects: Number of rectangles; about one per 13,000 cells by default.
        resolution: Cell size [m].

    Returns:
        The grid.
    """
    occ = np.zeros((size, size), dtype=bool)
    count = max(1, size * size // 13_000) if n_rects is None else n_rects
    for _ in range(count):
        r, c = rng.integers(0, size, 2)
        h, w = rng.integers(max(1, size // 400), max(2, size // 25), 2)
        occ[r : r + h, c : c + w] = True
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    return OccupancyGrid(occ, resolution=resolution)


def random_tick(
    rng: np.random.Generator,
    *,
    goal: bool | None = None,
    user: bool | None = None,
    n_obstacles: int | None = None,
    chair: ChairParams | None = None,
    delta: float = 0.5,
) -> Tick:
    """A random but plausible tick: a chair, maybe a goal, maybe a user, returns around it.

    Returns lie between just outside the chair's disc and a little beyond the activation
    distance, in clusters like the laser's.

    Args:
        rng: Random generator.
        goal: Whether there is a goal (random when None).
        user: Whether the user pushes the stick (random when None).
        n_obstacles: Number of returns (random 0..40 when None).
        chair: The chair (its radius and v_max).
        delta: Activation distance the returns are placed around [m].

    Returns:
        The tick.
    """
    p = chair or ChairParams()
    q = rng.uniform(-5.0, 5.0, 2)
    theta = float(rng.uniform(-math.pi, math.pi))
    has_goal = bool(rng.random() < 0.7) if goal is None else goal
    has_user = bool(rng.random() < 0.6) if user is None else user
    grad = None
    if has_goal:
        a = rng.uniform(-math.pi, math.pi)
        grad = p.v_max * rng.uniform(0.2, 1.0) * np.array([math.cos(a), math.sin(a)])
    u_h = p.v_max * rng.uniform(-1.0, 1.0, 2) if has_user else None
    k = int(rng.integers(0, 41)) if n_obstacles is None else n_obstacles
    centre = rng.uniform(-math.pi, math.pi)
    spread = rng.uniform(0.05, 2.0)
    bearings = centre + spread * rng.standard_normal(k)
    ranges = p.radius + rng.uniform(0.005, delta + 0.3, k)
    pts = q + ranges[:, None] * np.stack([np.cos(bearings), np.sin(bearings)], axis=1)
    nu = np.array([rng.uniform(-p.v_max, p.v_max), rng.uniform(-p.omega_max, p.omega_max)])
    return Tick(q, theta, u_h, grad, pts, nu)


def random_problem(
    rng: np.random.Generator, m: int
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """A projection QP like a tick's.

    It has m unit rows toward clustered returns and a reference velocity that violates some.

    Half the problems have the paper's rows (h = 0), half barrier rows (h = α (c − c_min) with
    clearances between 0 and 0.5 m).

    Args:
        rng: Random generator.
        m: Number of rows.

    Returns:
        (G, h, r).
    """
    centre = rng.uniform(-math.pi, math.pi)
    bearings = centre + rng.uniform(0.1, 1.5) * rng.standard_normal(m)
    G = np.stack([np.cos(bearings), np.sin(bearings)], axis=1)
    h = np.zeros(m) if rng.random() < 0.5 else 1.5 * (rng.uniform(0.0, 0.5, m) - 0.1)
    a = centre + rng.uniform(-1.2, 1.2)
    r = rng.uniform(0.2, 1.1) * np.array([math.cos(a), math.sin(a)])
    return G, h, r
