"""The geometry of :class:`~qpshare.control.tracking.MotionTracker`: scans, contact, thinning."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from qpshare.control._neighbours import TOL, buckets, nearest, search

__all__ = [
    "ScanPoints",
    "braking_entry",
    "chain_velocity",
    "entry",
    "hop_back",
    "hop_chains",
    "in_reach",
    "latest",
    "median_of",
    "squares",
]


@dataclass(frozen=True)
class ScanPoints:
    """One tick's returns and the unit tangent of the surface at each."""

    time: float
    points: NDArray[np.float64]
    tangents: NDArray[np.float64]

    @classmethod
    def of(cls, t: float, pts: NDArray[np.float64], cluster: float) -> ScanPoints:
        """The scan, with the unit tangent of the surface at each return.

        The tangent runs through the return's two nearest neighbours within ``cluster`` [m];
        it is zero for a return with fewer (that return keeps its whole displacement).
        """
        scan = cls(t, pts, np.zeros_like(pts))
        if len(pts) >= 3:
            nd, nj = scan.neighbours(pts, 3, cluster)
            _unit_tangents(pts, nd, nj, scan.tangents)
        return scan

    @functools.cached_property
    def tree(self) -> cKDTree:
        """The k-d tree of the returns (built for the few queries it decides)."""
        return cKDTree(self.points)

    def neighbours(
        self, queries: NDArray[np.float64], k: int, bound: float
    ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """The k nearest returns within ``bound`` [m] of each query, as the k-d tree finds them.

        Returns:
            Distances (n, k) [m] (inf: fewer within the bound) and indices (n, k) into
            :attr:`points` (its length: none).
        """
        return nearest(self.points, queries, k, bound, lambda: self.tree)


@njit(cache=True)
def _unit_tangents(
    pts: NDArray[np.float64],
    near_d: NDArray[np.float64],
    near_j: NDArray[np.int64],
    out: NDArray[np.float64],
) -> None:
    """Into ``out``: each return's unit tangent, from its third nearest to its second nearest.

    Only where both are within the bound (a finite ``near_d[:, 2]``) and differ; else zero.
    """
    for i in range(pts.shape[0]):
        if math.isfinite(near_d[i, 2]):
            tx = pts[near_j[i, 1], 0] - pts[near_j[i, 2], 0]
            ty = pts[near_j[i, 1], 1] - pts[near_j[i, 2], 1]
            length = math.hypot(tx, ty)
            if length > 0.0:
                out[i, 0] = tx / length
                out[i, 1] = ty / length


@njit(cache=True)
def chain_velocity(
    moved: NDArray[np.float64], since: NDArray[np.float64], now: float, min_age: float
) -> NDArray[np.float64]:
    """Each chain's displacement over its age [m/s]; NaN where it is younger than ``min_age``.

    A chain followed back from ``now`` [s] to ``since`` [s] moved ``moved`` [m].
    """
    out = np.full(moved.shape, np.nan)
    for i in range(moved.shape[0]):
        age = now - since[i]
        if age >= min_age:
            out[i, 0] = moved[i, 0] / age
            out[i, 1] = moved[i, 1] / age
    return out


@njit(cache=True)
def _enter(rx: float, ry: float, vx: float, vy: float, radius: float) -> float:
    """The smaller root s of |r + v·s| = radius for r = p − q (see :func:`entry`) [s]."""
    a = vx * vx + vy * vy
    b = 2.0 * (rx * vx + ry * vy)
    c = (rx * rx + ry * ry) - radius * radius
    if c <= 0.0:
        return 0.0
    disc = b * b - 4.0 * a * c
    if disc >= 0.0 and b < 0.0 and a > 0.0:
        return (-b - math.sqrt(max(disc, 0.0))) / (2.0 * max(a, 1e-300))
    return math.inf


@njit(cache=True)
def _entries(
    to_q: NDArray[np.float64], v: NDArray[np.float64], radius: float
) -> NDArray[np.float64]:
    out = np.empty(to_q.shape[0])
    for i in range(to_q.shape[0]):
        out[i] = _enter(-to_q[i, 0], -to_q[i, 1], v[i, 0], v[i, 1], radius)
    return out


@njit(cache=True)
def _braking_entries(
    to_q: NDArray[np.float64],
    v: NDArray[np.float64],
    s: NDArray[np.float64],
    moved: NDArray[np.float64],
    step: float,
    radius: float,
) -> NDArray[np.float64]:
    """The first chord of each relative way that enters the disc, and when [s].

    A point farther from q than it and the braking disc can close over the horizon (with a
    margin far above rounding) meets no chord: its chords are not solved.
    """
    out = np.full(to_q.shape[0], np.inf)
    last = s.shape[0] - 1
    braked = math.sqrt(moved[last, 0] * moved[last, 0] + moved[last, 1] * moved[last, 1])
    for i in range(to_q.shape[0]):
        px = -to_q[i, 0]
        py = -to_q[i, 1]
        gap = math.sqrt(px * px + py * py)
        run = math.sqrt(v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1]) * s[last]
        if gap - run - braked > radius + 1e-6:
            continue
        x0 = px + v[i, 0] * s[0] - moved[0, 0]
        y0 = py + v[i, 1] * s[0] - moved[0, 1]
        for j in range(s.shape[0] - 1):
            x1 = px + v[i, 0] * s[j + 1] - moved[j + 1, 0]
            y1 = py + v[i, 1] * s[j + 1] - moved[j + 1, 1]
            within = _enter(x0, y0, (x1 - x0) / step, (y1 - y0) / step, radius)
            if within <= step:
                out[i] = s[j] + within
                break
            x0 = x1
            y0 = y1
    return out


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
    out: NDArray[np.float64] = _entries(to_q, v, float(radius))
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
    met: NDArray[np.float64] = _braking_entries(to_q, v, s, moved, horizon / pieces, float(radius))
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


@njit(cache=True)
def hop_back(
    dist: NDArray[np.float64],
    j: NDArray[np.int64],
    alive: NDArray[np.bool_],
    at: NDArray[np.float64],
    at_tangent: NDArray[np.float64],
    moved: NDArray[np.float64],
    since: NDArray[np.float64],
    points: NDArray[np.float64],
    tangents: NDArray[np.float64],
    time: float,
) -> int:
    """One hop of the chains to an older scan, in place (its nearest returns already found).

    A chain stays alive while its return has a nearest return ``j`` in the older scan (a finite
    ``dist``); it then moves there and adds the hop's part across the older surface (the
    tangent at the older return, else the newer one's) to ``moved``, and ``since`` becomes the
    older scan's time.

    Args:
        dist: Distance to the nearest older return (k,) [m]; inf: none within the gate.
        j: Index of that return in ``points`` (k,).
        alive: Whether each chain goes on (k,), updated.
        at: Where each chain is (k, 2) [m], updated.
        at_tangent: The surface's unit tangent there (k, 2), updated.
        moved: Displacement across the surfaces so far (k, 2) [m], updated.
        since: Time of the oldest scan each chain reached (k,) [s], updated.
        points: The older scan's returns (m, 2) [m], m > 0.
        tangents: Their unit tangents (m, 2), zero where a return has no surface.
        time: The older scan's time [s].

    Returns:
        How many chains are still alive.
    """
    n_alive = 0
    for i in range(dist.shape[0]):
        ok = alive[i] and math.isfinite(dist[i])
        alive[i] = ok
        if not ok:  # as numpy's ``moved += where(alive, hop, 0.0)``: -0.0 becomes +0.0
            moved[i, 0] += 0.0
            moved[i, 1] += 0.0
            continue
        jj = j[i]
        hx = at[i, 0] - points[jj, 0]
        hy = at[i, 1] - points[jj, 1]
        ux = tangents[jj, 0]
        uy = tangents[jj, 1]
        if not (ux != 0.0 or uy != 0.0):
            ux = at_tangent[i, 0]
            uy = at_tangent[i, 1]
        along = (0.0 + hx * ux) + hy * uy  # as numpy's sum over a row: from +0
        moved[i, 0] += hx - along * ux
        moved[i, 1] += hy - along * uy
        at[i, 0] = points[jj, 0]
        at[i, 1] = points[jj, 1]
        at_tangent[i, 0] = tangents[jj, 0]
        at_tangent[i, 1] = tangents[jj, 1]
        since[i] = time
        n_alive += 1
    return n_alive


@njit(cache=True)
def hop_chains(
    points: NDArray[np.float64],
    tangents: NDArray[np.float64],
    time: float,
    gate: float,
    alive: NDArray[np.bool_],
    at: NDArray[np.float64],
    at_tangent: NDArray[np.float64],
    moved: NDArray[np.float64],
    since: NDArray[np.float64],
) -> tuple[int, int]:
    """:func:`hop_back` to an older scan with each live chain's nearest return within ``gate``.

    The nearest returns are those of :func:`~qpshare.control._neighbours.nearest`; where the
    k-d tree must decide one, nothing is changed and the caller hops with the tree's answers.

    Returns:
        (chains still alive, queries the tree must decide; when > 0 nothing was changed).
    """
    n = at.shape[0]
    nearest_j = np.zeros(n, dtype=np.int64)
    nearest_d = np.full(n, np.inf)  # squared, finite where found: all hop_back reads of it
    x0, y0, h, nx, ny, start, order = buckets(points, gate, TOL)
    ub = gate * gate
    best_d = np.empty(2)
    best_j = np.empty(2, dtype=np.int64)
    n_undecided = 0
    for i in range(n):
        if alive[i]:
            count, tie = search(
                points,
                x0,
                y0,
                h,
                nx,
                ny,
                start,
                order,
                at[i, 0],
                at[i, 1],
                1,
                ub,
                TOL,
                best_d,
                best_j,
            )
            n_undecided += tie
            if count > 0:
                nearest_d[i] = best_d[0]
                nearest_j[i] = best_j[0]
    if n_undecided:
        return 0, n_undecided
    n_alive = hop_back(
        nearest_d, nearest_j, alive, at, at_tangent, moved, since, points, tangents, time
    )
    return n_alive, 0


@njit(cache=True)
def median_of(
    near_d: NDArray[np.float64], near_j: NDArray[np.int64], raw: NDArray[np.float64], support: int
) -> NDArray[np.float64]:
    """The component-wise median of the known velocities among each return's neighbours.

    Args:
        near_d: Distance to each of a return's neighbours (k, n) [m]; inf: no neighbour.
        near_j: Their indices into ``raw`` (k, n).
        raw: Velocity of every return (m, 2) [m/s]; NaN rows have none.
        support: At least this many neighbours must have a velocity, else NaN.

    Returns:
        Velocities (k, 2) [m/s]: of the c known ones sorted, the mean of the ((c − 1) // 2)-th
        and the (c // 2)-th.
    """
    k, n = near_d.shape
    out = np.full((k, 2), np.nan)
    xs = np.empty(n)
    ys = np.empty(n)
    for i in range(k):
        c = 0
        for a in range(n):
            if math.isfinite(near_d[i, a]) and math.isfinite(raw[near_j[i, a], 0]):
                x = raw[near_j[i, a], 0]
                y = raw[near_j[i, a], 1]
                b = c
                while b > 0 and xs[b - 1] > x:  # insertion: at most n values
                    xs[b] = xs[b - 1]
                    b -= 1
                xs[b] = x
                b = c
                while b > 0 and ys[b - 1] > y:
                    ys[b] = ys[b - 1]
                    b -= 1
                ys[b] = y
                c += 1
        if c >= support:
            lo = (c - 1) // 2
            hi = c // 2
            out[i, 0] = 0.5 * (xs[lo] + xs[hi])
            out[i, 1] = 0.5 * (ys[lo] + ys[hi])
    return out


@njit(cache=True)
def in_reach(pts: NDArray[np.float64], qx: float, qy: float, reach: float) -> NDArray[np.float64]:
    """The finite points (k, 2) [m] within ``reach`` [m] of q, in order (hypot as numpy's)."""
    keep = np.zeros(pts.shape[0], dtype=np.bool_)
    for i in range(pts.shape[0]):
        x = pts[i, 0]
        y = pts[i, 1]
        if math.isfinite(x) and math.isfinite(y):
            keep[i] = math.hypot(x - qx, y - qy) <= reach
    return pts[keep]
