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
   more than ``min_speed`` (the noise floor of the estimate), or when it is faster than
   ``min_speed`` and its way meets the chair's disc, grown by ``contact_margin``, within the
   horizon: a slow body that passes the chair so close that it grazes it closes on q at less
   than its speed.  Over the chain's 0.2 s the range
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
7. A body that leaves the field of view goes on moving: each approaching return is also kept as
   a track (position, velocity, time seen) and, for up to ``coast`` seconds, moved along its
   velocity and predicted again from where it would be now, until a beam shows that place free.
   A person who walks on past the laser's edge into the blind sector beside the chair is still
   predicted where they walk, not only where they were last seen.
8. The chair yields: :attr:`MotionTracker.contact_time` is how soon any approaching return
   (seen or coasting) reaches the disc grown by ``contact_margin`` if the chair brakes now
   (from q's velocity, when :meth:`~MotionTracker.update` is given it, at ``decel``; a chair
   driving at a person meets them sooner than one that stands, and a way that misses a
   standing chair can meet a moving one); a finite value, passed to
   :func:`~qpshare.control.builder.build_tick` as ``contact_time``, stops the chair
   (``body_closing``).  The horizon is the chair's stopping
   time, so a chair that brakes at once is at rest when a body on a collision course arrives:
   rows alone keep q from closing on the predicted points, but not from sliding across the
   body's way, and a chair moving across a person's way when they meet has run into them.

The tracker keeps only the scans of the last ``baseline`` (and a tick), only returns within
``reach`` and only predictions of the next ``horizon``, so its memory is bounded.  It belongs to
the control layer: a real chair feeds it the same world-frame returns it feeds
:class:`~qpshare.control.memory.ReturnMemory`.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qpshare.control._tracking import (
    ScanPoints,
    braking_entry,
    chain_velocity,
    entry,
    hop_back,
    hop_chains,
    in_reach,
    latest,
    median_of,
    squares,
)
from qpshare.control.inputs import points as as_points
from qpshare.control.inputs import real, vec2
from qpshare.control.scan import Scan, beam_ranges
from qpshare.errors import InputError

__all__ = ["MotionTracker"]

_AT_REST = np.zeros(2)
_AT_REST.setflags(write=False)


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
        coast: How long a track of an approaching return is moved on along its velocity after
            it was last seen (point 7 above) [s]; 0 keeps no tracks.
        contact_margin: The disc grown by this much is what a body's way must meet to count
            as approaching whatever its closing speed, and to stop the chair [m].
        decel: The chair's braking deceleration [m/s²] (the default chair's a_max): when the
            chair's velocity is given to :meth:`update`, a body's way is met against the disc
            of a chair that brakes now, not of one that stands.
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
    coast: float = 1.5
    contact_margin: float = 0.05
    decel: float = 1.0
    _scans: deque[ScanPoints] = field(default_factory=deque, init=False, repr=False)
    _held: NDArray[np.float64] = field(
        default_factory=lambda: np.zeros((0, 3)), init=False, repr=False
    )
    """Earlier predictions still held: rows (x [m], y [m], the time they are held until [s])."""
    _tracks: NDArray[np.float64] = field(
        default_factory=lambda: np.zeros((0, 5)), init=False, repr=False
    )
    """Tracks of approaching returns: rows (x, y [m] when seen, vx, vy [m/s], time seen [s])."""
    contact_time: float = field(default=math.inf, init=False)
    """How soon an approaching return meets the grown disc of a chair braking now [s]; inf: none."""
    velocities: NDArray[np.float64] = field(
        default_factory=lambda: np.zeros((0, 2)), init=False, repr=False
    )
    """The velocity (k, 2) [m/s] of each return of the last update (NaN: not associated)."""
    points: NDArray[np.float64] = field(
        default_factory=lambda: np.zeros((0, 2)), init=False, repr=False
    )
    """The returns (k, 2) of the last update that :attr:`velocities` belong to [m]."""

    def __post_init__(self) -> None:
        for name in ("horizon", "baseline", "max_speed", "reach", "cluster", "cell", "decel"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise InputError(f"MotionTracker.{name}: expected a positive number, got {value}")
        for name in ("min_speed", "turn_speed", "noise", "clear_margin", "coast", "contact_margin"):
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
        self._tracks = np.zeros((0, 5))
        self.velocities = np.zeros((0, 2))
        self.points = np.zeros((0, 2))
        self.contact_time = math.inf

    def update(
        self,
        points: ArrayLike,
        q: ArrayLike,
        t: float,
        radius: float,
        scan: Scan | None = None,
        velocity: ArrayLike | None = None,
    ) -> NDArray[np.float64]:
        """Take this tick's returns and give back where the approaching ones will be.

        Args:
            points: World points (k, 2) of the returns sensed at time t [m].
            q: The chair's controlled point [m].
            t: Time [s]; a time earlier than the last starts the tracker again.
            radius: The chair's disc: predicted points stop this far from q [m].
            scan: The current laser scan, whose beams clear the held points they pass
                ``clear_margin`` beyond; None clears none.
            velocity: The velocity of q now [m/s]: a body counts as approaching, and
                :attr:`contact_time` is taken, against a chair that brakes from it at
                ``decel`` (a chair driving toward a person meets them sooner than one that
                stands).  None, or a non-finite value: a chair at rest.

        Returns:
            Predicted world points (m, 2) of the approaching returns [m], this tick's (of the
            returns seen and of the tracks coasting) and the earlier ones held (for less than
            ``horizon``, and not seen free); empty when nothing approaches (or no older scan is
            at hand yet, or q or t is not finite).  :attr:`contact_time` is set too.

        Raises:
            InputError: ``points`` is not (k, 2), ``q`` not a 2-vector, ``t`` or ``radius`` not
                a number.
        """
        pts = as_points(points, "points")
        p_q = vec2(q, "q")
        assert p_q is not None
        t = real(t, "t")
        radius = real(radius, "radius")
        u = _AT_REST if velocity is None else vec2(velocity, "velocity")
        assert u is not None
        if not (math.isfinite(u[0]) and math.isfinite(u[1])):
            u = _AT_REST
        if not (math.isfinite(p_q[0]) and math.isfinite(p_q[1]) and math.isfinite(t)):
            self.clear()  # no pose or no clock: nothing to follow
            return np.zeros((0, 2))
        if len(pts):
            pts = in_reach(pts, float(p_q[0]), float(p_q[1]), self.reach)
        if self._scans and self._scans[-1].time > t:  # time went back: start again
            self.clear()
        current = ScanPoints.of(t, pts, self.cluster)
        self.points = pts
        self._scans.append(current)
        while len(self._scans) > 1 and t - self._scans[1].time >= self.baseline - 1e-9:
            self._scans.popleft()
        held = self._held[self._held[:, 2] >= t - 1e-9]
        if not (len(pts) or len(held) or len(self._tracks)):  # nothing seen, held or coasting
            self.velocities = np.full((0, 2), np.nan)
            self._held = held
            self.contact_time = math.inf
            return np.zeros((0, 2))
        seen_free = None if scan is None else self._seen_free(scan)
        if seen_free is not None and len(held):
            held = held[~seen_free(held[:, :2])]
        if t - self._scans[0].time < 0.5 * self.baseline - 1e-9 or not len(pts):
            self.velocities = np.full((len(pts), 2), np.nan)
        else:
            self.velocities = self._smooth(pts, current, self._chain(pts))
        tracks, coasting = self._coasting(p_q, t, seen_free)
        contact = math.inf
        if len(tracks):
            fresh, _, contact = self._predict(
                coasting, tracks[:, 2:4], p_q, radius, turns=False, u=u
            )
        else:
            fresh = np.zeros((0, 3))
        if np.isfinite(self.velocities[:, 0]).any():
            seen, coming, soonest = self._predict(
                pts, self.velocities, p_q, radius, self.turns, u=u
            )
            # a track of a body still in view predicts what its own returns do, mostly
            fresh = np.concatenate([seen, self._outside(fresh, seen)])
            contact = min(contact, soonest)
            if self.coast > 0.0 and len(coming):
                v = self._clipped(self.velocities[coming])
                new = np.column_stack([pts[coming], v, np.full(len(coming), t)])
                tracks = np.concatenate([new, tracks])
                coasting = np.concatenate([pts[coming], coasting])
        self._tracks = latest(tracks, coasting, 4, self.cell)
        self.contact_time = contact
        fresh[:, 2] = t + self.horizon
        if self.hold:
            both = np.concatenate([fresh, held])
            self._held = latest(both, both, 2, self.cell)
            out = np.concatenate([fresh[:, :2], self._outside(self._held, fresh)[:, :2]])
        else:
            self._held, out = fresh, fresh[:, :2].copy()
        return out

    def _coasting(
        self,
        q: NDArray[np.float64],
        t: float,
        seen_free: Callable[[NDArray[np.float64]], NDArray[np.bool_]] | None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The tracks still coasting at time t, and where each would be now [m].

        A track coasts for ``coast`` after it was seen, while it stays within ``reach`` of q and
        ``seen_free`` (:meth:`_seen_free` of this tick's scan) does not show where it would be
        free.  A body seen again
        keeps its track besides the new ones: where the laser's view of it ends (at the edge of
        the field of view, half hidden) its estimate is at its worst, and the last good one
        goes on.
        """
        tracks = self._tracks
        if not len(tracks):
            return tracks, np.zeros((0, 2))
        tracks = tracks[t - tracks[:, 4] <= self.coast + 1e-9]
        at = tracks[:, :2] + tracks[:, 2:4] * (t - tracks[:, 4])[:, None]
        keep = np.hypot(*(at - q).T) <= self.reach
        if seen_free is not None and keep.any():
            keep[keep] = ~seen_free(at[keep])
        return tracks[keep], at[keep]

    def _clipped(self, v: NDArray[np.float64]) -> NDArray[np.float64]:
        """Velocities (k, 2) [m/s] no faster than ``max_speed``, each in its own direction."""
        out: NDArray[np.float64] = (
            v * np.minimum(1.0, self.max_speed / np.maximum(np.hypot(*v.T), 1e-12))[:, None]
        )
        return out

    def _seen_free(self, scan: Scan) -> Callable[[NDArray[np.float64]], NDArray[np.bool_]]:
        """Whether a beam of ``scan`` passes ``clear_margin`` beyond each of some points.

        The beam is the one whose angle lies nearest the point's bearing from the sensor, within
        half a beam's spacing (the angles are evenly spaced, in scan order).  Each beam is read
        once, as :func:`~qpshare.control.scan.beam_range` reads it: an invalid beam (NaN, a
        finite value out of range, 0) clears nothing, −inf is a return at the minimum range,
        +inf (nothing within range) clears.

        Returns:
            The test: world points (k, 2) [m] to a boolean array (k,).
        """
        angles = scan.angles
        readings: list[NDArray[np.float64]] = []  # read on the first test only
        sx, sy, heading = scan.origin
        a0 = float(angles[0]) if len(angles) else 0.0
        da = float(angles[1] - angles[0]) if len(angles) >= 2 else math.nan

        def free(pts: NDArray[np.float64]) -> NDArray[np.bool_]:
            if not (math.isfinite(da) and da != 0.0):
                return np.zeros(len(pts), dtype=bool)
            rel = pts - np.array([sx, sy])
            dist = np.hypot(*rel.T)
            bearing = np.arctan2(rel[:, 1], rel[:, 0]) - heading
            bearing = (bearing + math.pi) % (2.0 * math.pi) - math.pi
            j = np.floor((bearing - a0) / da + 0.5).astype(np.int64)
            inside = (j >= 0) & (j < len(angles))
            j = np.where(inside, j, 0)
            inside &= np.abs(bearing - (a0 + j * da)) <= 0.5 * abs(da) + 1e-12
            if not readings:
                lo, hi = float(scan.range_min), float(scan.range_max)
                readings.append(beam_ranges(np.asarray(scan.ranges, dtype=float), lo, hi))
            seen = readings[0][j]
            with np.errstate(invalid="ignore"):
                out: NDArray[np.bool_] = inside & (seen > dist + self.clear_margin)
            return out

        return free

    def _outside(
        self, held: NDArray[np.float64], fresh: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """The held points in squares that none of this tick's predictions reach."""
        if not len(fresh) or not len(held):
            return held
        out: NDArray[np.float64] = held[
            ~np.isin(squares(held, self.cell), squares(fresh, self.cell))
        ]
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
        at_tangent = self._scans[-1].tangents.copy()
        moved = np.zeros_like(pts)
        alive = np.ones(len(pts), dtype=bool)
        since = np.full(len(pts), self._scans[-1].time)
        later = self._scans[-1].time
        n_alive = len(pts)
        for scan in reversed(list(self._scans)[:-1]):
            if not len(scan.points) or not n_alive:
                break
            gate = self.max_speed * (later - scan.time) + self.noise
            n_alive, undecided = hop_chains(
                scan.points, scan.tangents, scan.time, gate, alive, at, at_tangent, moved, since
            )
            if undecided:  # the k-d tree decides some nearest returns: hop with its answers
                dist, j = scan.neighbours(at, 1, gate)
                n_alive = hop_back(
                    dist[:, 0],
                    j[:, 0],
                    alive,
                    at,
                    at_tangent,
                    moved,
                    since,
                    scan.points,
                    scan.tangents,
                    scan.time,
                )
            later = scan.time
        out: NDArray[np.float64] = chain_velocity(
            moved, since, self._scans[-1].time, 0.5 * self.baseline - 1e-9
        )
        return out

    def _smooth(
        self, pts: NDArray[np.float64], scan: ScanPoints, raw: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """The component-wise median of the velocities of each return's neighbours."""
        k = min(max(self.neighbours, self.support), len(pts))
        if k < self.support:
            return np.full((len(pts), 2), np.nan)
        near_d, near_j = scan.neighbours(pts, k, self.cluster)
        out: NDArray[np.float64] = median_of(near_d, near_j, raw, self.support)
        return out

    def _predict(
        self,
        pts: NDArray[np.float64],
        vel: NDArray[np.float64],
        q: NDArray[np.float64],
        radius: float,
        turns: bool,
        u: NDArray[np.float64] = _AT_REST,
    ) -> tuple[NDArray[np.float64], NDArray[np.int64], float]:
        """Points on the way of the moving returns that approach q, or could by turning.

        An approaching return's way runs along its velocity to the horizon or to the disc,
        whichever comes first; a turning one's (with ``turns``) straight to q, to the disc's
        edge.  Whether a way meets the grown disc, and when, is taken against a chair that
        brakes from q's velocity ``u`` (zero: a chair at rest).

        Returns:
            Rows (x [m], y [m], how far ahead [s]) of the predicted points; the indices into
            ``pts`` of the approaching returns; and the soonest time one of them reaches the
            disc grown by ``contact_margin`` [s] (inf when none does within the horizon).
        """
        known = np.flatnonzero(np.all(np.isfinite(vel), axis=1))
        if not len(known):
            return np.zeros((0, 3)), known, math.inf
        p, v = pts[known], self._clipped(vel[known])
        speed = np.minimum(np.hypot(*vel[known].T), self.max_speed)
        to_q = q - p
        gap = np.hypot(*to_q.T)
        e = to_q / np.maximum(gap, 1e-12)[:, None]
        room = np.maximum(gap - radius, 0.0)  # no farther than the edge of the disc
        steps = np.arange(1, self.samples + 1) / self.samples
        out = []
        closing = np.sum(v * e, axis=1)
        touch = braking_entry(to_q, v, u, self.decel, radius + self.contact_margin, self.horizon)
        meets = touch <= self.horizon
        coming = (closing > self.min_speed) | ((speed > self.min_speed) & meets)
        soonest = float(touch[coming & meets].min()) if np.any(coming & meets) else math.inf
        if coming.any():
            tau = np.minimum(self.horizon, entry(to_q[coming], v[coming], radius))
            at = tau[:, None] * steps
            way = p[coming, None, :] + v[coming, None, :] * at[..., None]
            out.append(np.concatenate([way, at[..., None]], axis=2))
        if turns:
            moving = speed > self.turn_speed
            if moving.any():
                tau = np.minimum(self.horizon, room[moving] / speed[moving])
                at = tau[:, None] * steps
                run = (speed[moving, None] * at)[..., None]
                way = p[moving, None, :] + e[moving, None, :] * run
                out.append(np.concatenate([way, at[..., None]], axis=2))
        result = np.concatenate([o.reshape(-1, 3) for o in out]) if out else np.zeros((0, 3))
        return result, known[coming], soonest
