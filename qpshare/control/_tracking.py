"""The geometry of :class:`~qpshare.control.tracking.MotionTracker`: scans, contact, thinning."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

__all__ = ["ScanPoints", "braking_entry", "entry", "latest", "squares"]


@dataclass(frozen=True)
class ScanPoints:
    """One tick's returns, their k-d tree and the unit tangent of the surface at each."""

    time: float
    points: NDArray[np.float64]
    tree: cKDTree
    tangents: NDArray[np.float64]

    @classmethod
    def of(cls, t: float, pts: NDArray[np.float64], cluster: float) -> ScanPoints:
        """The scan, with the unit tangent of the surface at each return.

        The tangent runs through the return's two nearest neighbours within ``cluster`` [m];
        it is zero for a return with fewer (that return keeps its whole displacement).
        """
        tree = cKDTree(pts)
        tangents = np.zeros_like(pts)
        if len(pts) >= 3:
            nd, nj = tree.query(pts, k=3, distance_upper_bound=cluster)
            surface = np.isfinite(nd[:, 2])
            a = pts[np.where(surface, nj[:, 1], 0)]
            b = pts[np.where(surface, nj[:, 2], 0)]
            tangent = a - b
            length = np.hypot(*tangent.T)
            surface &= length > 0.0
            tangents[surface] = tangent[surface] / length[surface, None]
        return cls(t, pts, tree, tangents)


def entry(to_q: NDArray[np.float64], v: NDArray[np.float64], radius: float) -> NDArray[np.float64]:
    """When each point p moving at v first reaches the disc of ``radius`` round q [s].

    The smaller root s of |p − q + v·s| = radius, that is of a·s² + b·s + c = 0 with a = |v|²,
    b = 2·(p − q)·v and c = |p − q|² − radius²; 0 for a point already on or in the disc, +inf
    for one whose way misses it (or that moves away from it).

    Args:
        to_q: q − p of each point (k, 2) [m].
        v: The velocity of each (k, 2) [m/s].
        radius: The disc's radius [m].
    """
    rel = -to_q
    a = np.sum(v * v, axis=1)
    b = 2.0 * np.sum(rel * v, axis=1)
    c = np.sum(rel * rel, axis=1) - radius * radius
    disc = b * b - 4.0 * a * c
    meets = (disc >= 0.0) & (b < 0.0) & (a > 0.0)
    root = (-b - np.sqrt(np.maximum(disc, 0.0))) / (2.0 * np.maximum(a, 1e-300))
    out: NDArray[np.float64] = np.where(c <= 0.0, 0.0, np.where(meets, root, np.inf))
    return out


def braking_entry(
    to_q: NDArray[np.float64],
    v: NDArray[np.float64],
    u: NDArray[np.float64],
    decel: float,
    radius: float,
    horizon: float,
    pieces: int = 32,
) -> NDArray[np.float64]:
    """When each point p moving at v first reaches the disc round a chair that brakes now [s].

    The disc's centre starts at q with velocity u and brakes along it at ``decel`` until it
    stops: q(s) = q + u (σ − σ²/(2T)), σ = min(s, T), T = |u| / decel.  Over ``horizon`` the
    relative way p + v s − q(s) is cut into ``pieces`` chords, each solved exactly as
    :func:`entry` solves a straight way (the chords differ from the curve by at most
    decel·(horizon/pieces)²/8).  With u = 0 this is :func:`entry`.

    Args:
        to_q: q − p of each point (k, 2) [m].
        v: The velocity of each (k, 2) [m/s].
        u: The velocity of q now (2,) [m/s].
        decel: The chair's braking deceleration [m/s²].
        radius: The disc's radius [m].
        horizon: How far ahead to look [s].
        pieces: Chords over the horizon.

    Returns:
        The time of each (k,) [s]: 0 for a point already in the disc, +inf for one that does not
        reach it within the horizon.
    """
    speed = float(np.hypot(u[0], u[1]))
    if speed == 0.0 or not len(to_q):
        still = entry(to_q, v, radius)
        out: NDArray[np.float64] = np.where(still <= horizon, still, np.inf)
        return out
    stop = speed / decel
    s = np.linspace(0.0, horizon, pieces + 1)
    sigma = np.minimum(s, stop)
    moved = (sigma - sigma * sigma / (2.0 * stop))[:, None] * u  # (pieces + 1, 2)
    rel = -to_q[:, None, :] + v[:, None, :] * s[None, :, None] - moved[None, :, :]
    step = horizon / pieces
    chord = (rel[:, 1:] - rel[:, :-1]) / step
    within = entry(-rel[:, :-1].reshape(-1, 2), chord.reshape(-1, 2), radius).reshape(
        len(to_q), pieces
    )
    hit = within <= step
    first = np.argmax(hit, axis=1)
    k = np.arange(len(to_q))
    met: NDArray[np.float64] = np.where(hit[k, first], s[first] + within[k, first], np.inf)
    return met


def squares(pts: NDArray[np.float64], cell: float) -> NDArray[np.void]:
    """The ``cell`` square [m] of each point (the first two columns), as one comparable value."""
    key = np.ascontiguousarray(np.floor(pts[:, :2] / cell).astype(np.int64))
    out: NDArray[np.void] = key.view(np.dtype((np.void, 16))).ravel()
    return out


def latest(
    rows: NDArray[np.float64], at: NDArray[np.float64], when: int, cell: float
) -> NDArray[np.float64]:
    """One row per ``cell`` square [m] of ``at`` (a point per row): the one latest in ``when``.

    Args:
        rows: The rows (k, m).
        at: The point (k, 2+) of each row whose square counts [m].
        when: The column of ``rows`` that orders them in time.
        cell: The side of a square [m].
    """
    if len(rows) < 2:
        return rows
    square = squares(at, cell)
    order = np.lexsort((-rows[:, when], square))
    square = square[order]
    first = np.ones(len(order), dtype=bool)
    first[1:] = square[1:] != square[:-1]
    kept: NDArray[np.float64] = rows[order[first]]
    return kept
