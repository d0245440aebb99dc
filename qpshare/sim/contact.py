"""Whose collision it was: the contact normal of a collision and the chair's motion along it.

A collision is *at fault* when the chair was moving toward what it hit at contact: the velocity
of q along the unit normal from q to the nearest point of the obstacle exceeds
:data:`MOVING_TOWARD` (a chair at rest, or moving along or away from the contact, was *struck*:
a person walked into it).  The chair's own velocity counts, not the velocity relative to the
obstacle: a chair backing away slower than a person walks into it did not cause the contact.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qpshare.planning.grid import OccupancyGrid
from qpshare.sim.world import World

__all__ = ["MOVING_TOWARD", "at_fault", "contact_normal", "nearest_wall_point"]

MOVING_TOWARD = 1e-3
"""Speed of q toward the contact above which the chair counts as moving toward it [m/s]."""


def nearest_wall_point(
    grid: OccupancyGrid, q: NDArray[np.float64], reach: float
) -> NDArray[np.float64] | None:
    """The nearest point of an occupied cell to q within ``reach`` [m], or None."""
    res = grid.resolution
    cell = grid.world_to_cell(q.reshape(1, 2))[0]
    k = math.ceil(reach / res) + 1
    rows, cols = grid.shape
    r0, r1 = max(0, int(cell[0]) - k), min(rows, int(cell[0]) + k + 1)
    c0, c1 = max(0, int(cell[1]) - k), min(cols, int(cell[1]) + k + 1)
    if r0 >= r1 or c0 >= c1:
        return None
    occ = np.argwhere(grid.occupied[r0:r1, c0:c1])
    if not len(occ):
        return None
    centres = grid.cell_to_world(occ + np.array([r0, c0]))
    # nearest point of each occupied square: the centre clamped toward q by half a cell
    half = 0.5 * res
    yaw = grid.origin[2]
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s], [s, c]])
    local = (q - centres) @ rot  # q in each cell's frame
    nearest = centres + np.clip(local, -half, half) @ rot.T
    gaps = np.hypot(*(nearest - q).T)
    i = int(np.argmin(gaps))
    return nearest[i] if gaps[i] <= reach else None


def contact_normal(
    world: World, q: ArrayLike, t: float, reach: float = 1.0
) -> NDArray[np.float64] | None:
    """Unit normal from q to the nearest point of any obstacle at time t.

    Args:
        world: The true world.
        q: The chair's centre [m].
        t: Time [s].
        reach: Only obstacles within this distance of q count [m].

    Returns:
        The unit vector (2,), or None when nothing lies within reach (or q is at the point).
    """
    p = np.asarray(q, dtype=float).reshape(2)
    candidates: list[NDArray[np.float64]] = []
    wall = nearest_wall_point(world.grid, p, reach)
    if wall is not None:
        candidates.append(wall)
    snap = world.snapshot(t)
    for x, y, radius in snap.circles:
        centre = np.array([x, y])
        away = p - centre
        d = math.hypot(away[0], away[1])
        if d > 0.0:
            candidates.append(centre + radius * away / d)
    for ax, ay, bx, by in snap.segments:
        a, e = np.array([ax, ay]), np.array([bx - ax, by - ay])
        ee = float(e @ e)
        u = 0.0 if ee == 0.0 else min(1.0, max(0.0, float((p - a) @ e) / ee))
        candidates.append(a + u * e)
    if not candidates:
        return None
    pts = np.array(candidates)
    gaps = np.hypot(*(pts - p).T)
    i = int(np.argmin(gaps))
    if gaps[i] == 0.0 or gaps[i] > reach:
        return None
    out: NDArray[np.float64] = (pts[i] - p) / gaps[i]
    return out


def at_fault(velocity: ArrayLike, normal: NDArray[np.float64] | None) -> bool:
    """Whether a chair moving at ``velocity`` (of q) [m/s] moved toward the contact ``normal``.

    Without a normal (nothing found near q) the chair is blamed: a collision is never excused
    for want of knowing what was hit.
    """
    v = np.asarray(velocity, dtype=float).reshape(2)
    if normal is None:
        return bool(np.any(v != 0.0))
    return float(v @ normal) > MOVING_TOWARD
