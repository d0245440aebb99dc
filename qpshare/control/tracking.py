"""Where the returns that move toward the chair will be: a tracker of moving returns.

The obstacle rows treat every return as still, so a chair that is braking for a person who
walks toward it is still moving toward them when they meet: the barrier lets q approach a
return at a speed that falls to zero at the clearance, but the person closes the rest of the gap
and the acceleration limits do not let the chair reverse in time.  The tracker estimates how each
nearby return moves between scans and hands back, for the returns that approach q, the point
where they will be ``horizon`` seconds on (no nearer than the edge of the chair's disc).  Added to
a tick's obstacle points, those make the rows keep the disc away from where the person will be,
so the chair stops or backs away in time (and is struck, if at all, at rest or moving away).

The estimate, for each current return p (world frame, within ``reach`` of q):

1. Followed back scan by scan over the last ``baseline`` seconds: at each hop, the nearest
   return o of the scan before, gated at what a body moving at ``max_speed`` (plus range
   noise) can travel in a tick.  Short hops keep a body walking past another on its own
   returns.  A chain ends at its first miss and needs half the baseline to give a velocity.
2. Of each hop only the part across the surface counts: the displacement minus its component
   along the surface's tangent at o (the line through o's two nearest neighbours; where o has
   none, the newer return's).  A surface seen from a moving chair is sampled at other points
   in each scan, so only the motion across it is observable; that is also the part that brings
   it nearer.  A return without neighbours keeps the whole displacement.
3. The component-wise median of those velocities over p's ``neighbours`` nearest current returns
   within ``cluster`` of p (at least ``support`` of them with a velocity), so that one wrong
   association at an occlusion edge, or a lone return, does not count.
4. A return counts as approaching when that velocity, clipped to ``max_speed``, closes on q at
   more than ``min_speed``: the noise floor of the estimate.  Over the chain's 0.2 s the range
   noise of a laser (σ = 1 cm) gives a still point √2·σ/0.2 s ≈ 0.07 m/s, the median of five
   about half that; a wall seen from a chair driving along it for 50 s (145,000 medians) reaches
   0.14–0.16 m/s, and the still circles of the soak's room seen from a chair that wanders and
   turns among them 0.2–0.25 m/s (at 0.2 m/s, 13 % of its first 2,000 ticks had predictions,
   and rows from them; at 0.25 m/s none within reach of a row).  ``min_speed`` = 0.25 m/s lies
   just above that floor and below the slowest walker: a body closing faster than the noise can
   explain is a body, whatever its speed (a threshold above the speed of a slow body lets the
   rows treat it as still, and a chair that creeps toward it at a centimetre per second is
   still moving toward it when it arrives).
   Any body moving faster than ``turn_speed`` may also turn toward q (``turns``).
5. The way of a closing return runs along its velocity for ``horizon``, or until it meets the
   chair's disc (the first root of |p − q + v·s| = radius, closed form): a body that will pass
   beside the chair is predicted all the way past it, not only up to the gap divided by the
   closing speed, which shrinks to nothing as it comes abeam.
6. A prediction stands for the horizon: every point of a tick's prediction is held until
   ``horizon`` after the tick, although later scans no longer see the body (it has gone into the
   blind sector beside the chair, or behind another), unless a beam of the current laser scan
   passes ``clear_margin`` beyond it, which shows that space free.  A track that leaves the
   field of view is not a track that has stopped: the body stays wherever it could be until the
   horizon passes or a beam shows it is not there, and the rows from those points keep the chair
   from moving toward any of them.

The tracker keeps only the scans of the last ``baseline`` (and a tick), only returns within
``reach`` and only predictions of the next ``horizon``, so its memory is bounded.  It belongs to
the control layer: a real chair feeds it the same world-frame returns it feeds
:class:`~qpshare.control.memory.ReturnMemory`.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from qpshare.control.inputs import points as as_points
from qpshare.control.inputs import real, vec2
from qpshare.control.scan import Scan
from qpshare.errors import InputError

__all__ = ["MotionTracker"]


@dataclass(frozen=True)
class _Scan:
    """One tick's returns, their k-d tree and the unit tangent of the surface at each."""

    time: float
    points: NDArray[np.float64]
    tree: cKDTree
    tangents: NDArray[np.float64]

    @classmethod
    def of(cls, t: float, pts: NDArray[np.float64], cluster: float) -> _Scan:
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


def _entry(to_q: NDArray[np.float64], v: NDArray[np.float64], radius: float) -> NDArray[np.float64]:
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


@dataclass
class MotionTracker:
    """Velocities of nearby returns between scans, and the predicted points of approaching ones.

    Attributes:
        horizon: τ, how far ahead an approaching return is predicted [s]; the default is the
            default chair's stopping time from full speed, v_max / a_max.
        baseline: Returns are followed back through the scans of this long [s].
        max_speed: Fastest body to expect: the association gate and the clip of a velocity
            [m/s].
        min_speed: Closing speed on q above which a return counts as approaching: above the
            noise floor of the estimate [m/s].
        turn_speed: Speed (any direction) above which a body may turn toward q [m/s].
        reach: Only returns within this distance of q are tracked [m].
        neighbours: The velocity of a return is the median over this many nearest returns.
        cluster: ... that lie within this distance of it [m].
        support: ... of which at least this many must have a velocity: a body is seen by
            several returns (a person 3 m away spans about 19 beams of 0.5°), a lone return
            that comes and goes at an edge of the map is not one.
        noise: Range noise allowed for in the gate [m].
        samples: Points on the way of each approaching return, at τ/samples, ..., τ: the
            chair must not close on any place the body will pass through.
        turns: A return that moves faster than ``turn_speed`` in any direction may turn toward
            q: it also gets points on the straight way to q at its speed.  A person walking
            beside or ahead of the chair can turn round faster than the chair can stop.
        hold: Keep each predicted point for ``horizon`` after its tick, or until a beam shows
            it free (point 6 above); False gives this tick's predictions only.
        clear_margin: A beam clears a held point only if it reaches this much beyond it [m].
        cell: Held points are thinned to one per square of this size [m] (the one held
            longest), and none is given in a square that this tick's predictions reach:
            successive predictions of one body overlap, and each point is a row of the QP.
    """

    horizon: float = 0.8
    baseline: float = 0.25
    max_speed: float = 2.0
    min_speed: float = 0.25
    turn_speed: float = 0.5
    reach: float = 3.0
    neighbours: int = 5
    support: int = 3
    cluster: float = 0.3
    noise: float = 0.05
    samples: int = 4
    turns: bool = True
    hold: bool = True
    cell: float = 0.04
    clear_margin: float = 0.1
    _scans: deque[_Scan] = field(default_factory=deque, init=False, repr=False)
    _held: NDArray[np.float64] = field(
        default_factory=lambda: np.zeros((0, 3)), init=False, repr=False
    )
    """Earlier predictions still held: rows (x [m], y [m], the time they are held until [s])."""
    velocities: NDArray[np.float64] = field(
        default_factory=lambda: np.zeros((0, 2)), init=False, repr=False
    )
    """The velocity (k, 2) [m/s] of each return of the last update (NaN: not associated)."""

    def __post_init__(self) -> None:
        for name in ("horizon", "baseline", "max_speed", "reach", "cluster", "cell"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise InputError(f"MotionTracker.{name}: expected a positive number, got {value}")
        for name in ("min_speed", "turn_speed", "noise", "clear_margin"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise InputError(
                    f"MotionTracker.{name}: expected a non-negative number, got {value}"
                )
        if self.samples < 1:
            raise InputError(f"MotionTracker.samples: expected >= 1, got {self.samples}")
        if self.support < 1:
            raise InputError(f"MotionTracker.support: expected >= 1, got {self.support}")
        if self.neighbours < 1:
            raise InputError(f"MotionTracker.neighbours: expected >= 1, got {self.neighbours}")

    def clear(self) -> None:
        """Forget every scan (a new episode, or a jump of the pose)."""
        self._scans.clear()
        self._held = np.zeros((0, 3))
        self.velocities = np.zeros((0, 2))

    def update(
        self,
        points: ArrayLike,
        q: ArrayLike,
        t: float,
        radius: float,
        scan: Scan | None = None,
    ) -> NDArray[np.float64]:
        """Take this tick's returns and give back where the approaching ones will be.

        Args:
            points: World points (k, 2) of the returns sensed at time t [m].
            q: The chair's controlled point [m].
            t: Time [s]; a time earlier than the last starts the tracker again.
            radius: The chair's disc: predicted points stop this far from q [m].
            scan: The current laser scan, whose beams clear the held points they pass
                ``clear_margin`` beyond; None clears none.

        Returns:
            Predicted world points (m, 2) of the approaching returns [m], this tick's and the
            earlier ones held (for less than ``horizon``, and not seen free); empty when
            nothing approaches (or no older scan is at hand yet, or q or t is not finite).

        Raises:
            InputError: ``points`` is not (k, 2), ``q`` not a 2-vector, ``t`` or ``radius`` not
                a number.
        """
        pts = as_points(points, "points")
        p_q = vec2(q, "q")
        assert p_q is not None
        t = real(t, "t")
        radius = real(radius, "radius")
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if not np.all(np.isfinite(p_q)) or not math.isfinite(t):
            self.clear()  # no pose or no clock: nothing to follow
            return np.zeros((0, 2))
        pts = pts[np.hypot(*(pts - p_q).T) <= self.reach]
        if self._scans and self._scans[-1].time > t:  # time went back: start again
            self.clear()
        current = _Scan.of(t, pts, self.cluster)
        self._scans.append(current)
        while len(self._scans) > 1 and t - self._scans[1].time >= self.baseline - 1e-9:
            self._scans.popleft()
        held = self._held[self._held[:, 2] >= t - 1e-9]
        if scan is not None and len(held):
            held = held[~self._seen_free(held[:, :2], scan)]
        if t - self._scans[0].time < 0.5 * self.baseline - 1e-9 or not len(pts):
            self.velocities = np.full((len(pts), 2), np.nan)
            fresh = np.zeros((0, 3))
        else:
            self.velocities = self._smooth(pts, current.tree, self._chain(pts))
            fresh = self._predict(pts, self.velocities, p_q, radius)
            fresh[:, 2] = t + self.horizon
        if self.hold:
            self._held = self._thin(np.concatenate([fresh, held]))
            out = np.concatenate([fresh[:, :2], self._outside(self._held, fresh)[:, :2]])
        else:
            self._held, out = fresh, fresh[:, :2].copy()
        return out

    def _seen_free(self, pts: NDArray[np.float64], scan: Scan) -> NDArray[np.bool_]:
        """Whether a beam of ``scan`` passes ``clear_margin`` beyond each point.

        The beam is the one whose angle lies nearest the point's bearing from the sensor, within
        half a beam's spacing (the angles are evenly spaced, in scan order); NaN (invalid) and
        −inf (closer than the minimum) clear nothing, +inf (nothing within range) clears.
        """
        out = np.zeros(len(pts), dtype=bool)
        angles = scan.angles
        if len(angles) < 2:
            return out
        sx, sy, heading = scan.origin
        rel = pts - np.array([sx, sy])
        dist = np.hypot(*rel.T)
        bearing = np.arctan2(rel[:, 1], rel[:, 0]) - heading
        bearing = (bearing + math.pi) % (2.0 * math.pi) - math.pi
        a0, da = float(angles[0]), float(angles[1] - angles[0])
        if not (math.isfinite(da) and da != 0.0):
            return out
        j = np.floor((bearing - a0) / da + 0.5).astype(np.int64)
        inside = (j >= 0) & (j < len(angles))
        j = np.where(inside, j, 0)
        inside &= np.abs(bearing - (a0 + j * da)) <= 0.5 * abs(da) + 1e-12
        seen = np.asarray(scan.ranges, dtype=float)[j]
        with np.errstate(invalid="ignore"):
            free: NDArray[np.bool_] = inside & (seen > dist + self.clear_margin)
        return free

    def _squares(self, pts: NDArray[np.float64]) -> NDArray[np.void]:
        """The ``cell`` square of each point, as one comparable value."""
        key = np.ascontiguousarray(np.floor(pts[:, :2] / self.cell).astype(np.int64))
        out: NDArray[np.void] = key.view(np.dtype((np.void, 16))).ravel()
        return out

    def _thin(self, pts: NDArray[np.float64]) -> NDArray[np.float64]:
        """One point per ``cell`` square: the one predicted for the latest time."""
        if len(pts) < 2:
            return pts
        square = self._squares(pts)
        order = np.lexsort((-pts[:, 2], square))
        square, pts = square[order], pts[order]
        first = np.ones(len(pts), dtype=bool)
        first[1:] = square[1:] != square[:-1]
        kept: NDArray[np.float64] = pts[first]
        return kept

    def _outside(
        self, held: NDArray[np.float64], fresh: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """The held points in squares that none of this tick's predictions reach."""
        if not len(fresh) or not len(held):
            return held
        out: NDArray[np.float64] = held[~np.isin(self._squares(held), self._squares(fresh))]
        return out

    def _chain(self, pts: NDArray[np.float64]) -> NDArray[np.float64]:
        """Velocity of each return across the surfaces, followed back scan by scan.

        Each hop is the nearest return of the scan before, gated at what ``max_speed`` (and
        the noise) allows in that tick, so a body moving past another is followed by its own
        returns; only the displacement across the older surface counts.  A chain ends at its
        first miss and gives a velocity when it reaches back half the baseline or more (a body
        that has just come out from behind a door has one after three ticks).
        """
        at = pts.copy()
        at_tangent = self._scans[-1].tangents
        moved = np.zeros_like(pts)
        alive = np.ones(len(pts), dtype=bool)
        since = np.full(len(pts), self._scans[-1].time)
        later = self._scans[-1].time
        for scan in reversed(list(self._scans)[:-1]):
            if not len(scan.points) or not alive.any():
                break
            gate = self.max_speed * (later - scan.time) + self.noise
            dist, j = scan.tree.query(at, k=1, distance_upper_bound=gate)
            alive &= np.isfinite(dist)
            j = np.where(alive, j, 0)
            o = scan.points[j]
            hop = at - o
            # the older surface's tangent, else the newer one's: a wall sampled sparsely at a
            # grazing angle has its samples slide along it, which is not motion
            unit = scan.tangents[j]
            unit = np.where(np.any(unit != 0.0, axis=1)[:, None], unit, at_tangent)
            hop -= np.sum(hop * unit, axis=1)[:, None] * unit
            moved += np.where(alive[:, None], hop, 0.0)
            at = np.where(alive[:, None], o, at)
            at_tangent = np.where(alive[:, None], scan.tangents[j], at_tangent)
            since = np.where(alive, scan.time, since)
            later = scan.time
        age = self._scans[-1].time - since
        out = np.full_like(pts, np.nan)
        long = age >= 0.5 * self.baseline - 1e-9
        out[long] = moved[long] / age[long, None]
        return out

    def _smooth(
        self, pts: NDArray[np.float64], tree: cKDTree, raw: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """The component-wise median of the velocities of each return's neighbours."""
        k = min(max(self.neighbours, self.support), len(pts))
        if k < self.support:
            return np.full((len(pts), 2), np.nan)
        near_d, near_j = tree.query(pts, k=k, distance_upper_bound=self.cluster)
        near_d = np.reshape(near_d, (len(pts), k))
        near_j = np.reshape(near_j, (len(pts), k))
        ok = np.isfinite(near_d)
        stack = np.where(ok[..., None], raw[np.where(ok, near_j, 0)], np.nan)
        count = np.sum(np.isfinite(stack[..., 0]), axis=1)
        enough = count >= self.support
        out = np.full((len(pts), 2), np.nan)
        if enough.any():
            # the median of the first `count` of each sorted row (NaN sorts last): what
            # np.nanmedian gives, without its per-row Python loop
            ordered = np.sort(stack[enough], axis=1)
            c = count[enough]
            lo = ((c - 1) // 2)[:, None, None]
            hi = (c // 2)[:, None, None]
            pick = np.take_along_axis
            out[enough] = (0.5 * (pick(ordered, lo, axis=1) + pick(ordered, hi, axis=1)))[:, 0]
        return out

    def _predict(
        self,
        pts: NDArray[np.float64],
        vel: NDArray[np.float64],
        q: NDArray[np.float64],
        radius: float,
    ) -> NDArray[np.float64]:
        """Points on the way of the moving returns that close on q, or could by turning.

        A closing return's way runs along its velocity to the horizon or to the disc, whichever
        comes first; a turning one's straight to q, to the disc's edge.

        Returns:
            Rows (x [m], y [m], how far ahead [s]) of the predicted points.
        """
        known = np.all(np.isfinite(vel), axis=1)
        if not known.any():
            return np.zeros((0, 3))
        p, v = pts[known], vel[known]
        speed = np.hypot(*v.T)
        v = v * np.minimum(1.0, self.max_speed / np.maximum(speed, 1e-12))[:, None]
        speed = np.minimum(speed, self.max_speed)
        to_q = q - p
        gap = np.hypot(*to_q.T)
        e = to_q / np.maximum(gap, 1e-12)[:, None]
        room = np.maximum(gap - radius, 0.0)  # no farther than the edge of the disc
        steps = np.arange(1, self.samples + 1) / self.samples
        out = []
        closing = np.sum(v * e, axis=1)
        coming = closing > self.min_speed
        if coming.any():
            tau = np.minimum(self.horizon, _entry(to_q[coming], v[coming], radius))
            at = tau[:, None] * steps
            way = p[coming, None, :] + v[coming, None, :] * at[..., None]
            out.append(np.concatenate([way, at[..., None]], axis=2))
        if self.turns:
            moving = speed > self.turn_speed
            if moving.any():
                tau = np.minimum(self.horizon, room[moving] / speed[moving])
                at = tau[:, None] * steps
                run = (speed[moving, None] * at)[..., None]
                way = p[moving, None, :] + e[moving, None, :] * run
                out.append(np.concatenate([way, at[..., None]], axis=2))
        if not out:
            return np.zeros((0, 3))
        result: NDArray[np.float64] = np.concatenate([o.reshape(-1, 3) for o in out])
        return result
