"""The tracker of moving returns against closed forms, and in closed loop against a walker."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.typing import NDArray

from qpshare.control._tracking import braking_entry, entry, in_reach
from qpshare.control.chair import ChairParams
from qpshare.control.constraints import ObstacleConstraint
from qpshare.control.scan import Scan
from qpshare.control.tracking import MotionTracker
from qpshare.errors import InputError
from qpshare.planning.grid import OccupancyGrid
from qpshare.sim.people import Crowd, Person
from qpshare.sim.scenarios import COORDINATORS, make_coordinator
from qpshare.sim.simulator import Simulator
from qpshare.sim.users import Careless
from qpshare.sim.world import World

DT = 0.05
RADIUS = 0.35
BEAMS = np.linspace(-math.pi / 2, math.pi / 2, 361)


def _ray_circle(
    origin: NDArray[np.float64], heading: float, centre: NDArray[np.float64], r: float
) -> NDArray[np.float64]:
    """Where the beams of a 180° laser at ``origin`` first meet a circle (closed form)."""
    d = np.stack([np.cos(BEAMS + heading), np.sin(BEAMS + heading)], axis=1)
    oc = origin - centre
    b = d @ oc
    disc = b * b - (oc @ oc - r * r)
    t = -b - np.sqrt(np.maximum(disc, 0.0))
    hit = (disc > 0.0) & (t > 0.0)
    out: NDArray[np.float64] = origin + d[hit] * t[hit, None]
    return out


def _noisy(
    points: NDArray[np.float64], origin: NDArray[np.float64], rng: np.random.Generator
) -> NDArray[np.float64]:
    """Range noise of 1 cm along each beam."""
    rel = points - origin
    r = np.hypot(*rel.T)
    out: NDArray[np.float64] = origin + rel * ((r + rng.normal(0.0, 0.01, len(r))) / r)[:, None]
    return out


def test_a_point_moving_at_a_known_velocity_is_predicted_on_its_way() -> None:
    tracker = MotionTracker(support=1, turns=False, hold=False)
    q = np.zeros(2)
    v = np.array([-1.0, 0.2])
    start = np.array([3.0, 0.0])
    for k in range(6):
        out = tracker.update([start + v * k * DT], q, k * DT, RADIUS)
    p = start + v * 5 * DT
    np.testing.assert_allclose(tracker.velocities, v[None, :], atol=1e-12)
    steps = np.arange(1, tracker.samples + 1) / tracker.samples
    np.testing.assert_allclose(out, p + v * (tracker.horizon * steps)[:, None], atol=1e-12)


def test_no_velocity_before_half_the_baseline() -> None:
    tracker = MotionTracker(support=1, turns=False, hold=False)
    q = np.zeros(2)
    for k in range(3):  # 0.1 s of history < baseline / 2 = 0.125 s
        out = tracker.update([[2.0 - k * DT, 0.0]], q, k * DT, RADIUS)
    assert len(out) == 0 and np.isnan(tracker.velocities).all()
    out = tracker.update([[2.0 - 3 * DT, 0.0]], q, 3 * DT, RADIUS)
    np.testing.assert_allclose(tracker.velocities, [[-1.0, 0.0]], atol=1e-12)
    assert len(out) == tracker.samples


def test_near_the_disc_the_prediction_stops_at_its_edge() -> None:
    tracker = MotionTracker(support=1, turns=False, hold=False)
    q = np.array([1.0, 1.0])
    for k in range(6):
        out = tracker.update([[1.8 - 1.2 * k * DT, 1.0]], q, k * DT, RADIUS)
    # 0.5 m from q, closing at 1.2 m/s: τ = (0.5 − 0.35)/1.2 s < horizon
    p = 1.8 - 1.2 * 5 * DT
    np.testing.assert_allclose(out[-1], [1.0 + RADIUS, 1.0], atol=1e-12)
    assert np.all(out[:, 0] <= p + 1e-12) and np.all(out[:, 0] >= 1.0 + RADIUS - 1e-12)


@pytest.mark.parametrize("v", [(1.0, 0.0), (0.0, 1.0), (0.0, -1.0), (-0.15, 0.0)])
def test_receding_passing_and_slow_points_give_nothing(v: tuple[float, float]) -> None:
    tracker = MotionTracker(support=1, turns=False, hold=False)
    q = np.zeros(2)
    start = np.array([2.0, 0.0])
    outs = [tracker.update([start + np.array(v) * k * DT], q, k * DT, RADIUS) for k in range(10)]
    assert all(len(o) == 0 for o in outs)
    np.testing.assert_allclose(tracker.velocities, [v], atol=1e-12)  # measured, not predicted


@pytest.mark.parametrize("speed", [0.3, 0.4])
def test_a_body_slower_than_a_walker_but_above_the_noise_floor_is_predicted(speed: float) -> None:
    """A slow body (a scripted 0.4 m/s obstacle, a shuffling person) is not left to the rows."""
    tracker = MotionTracker(support=1, turns=False, hold=False)
    q = np.zeros(2)
    v = np.array([-speed, 0.0])
    start = np.array([1.5, 0.0])
    for k in range(6):
        out = tracker.update([start + v * k * DT], q, k * DT, RADIUS)
    p = start + v * 5 * DT
    steps = np.arange(1, tracker.samples + 1) / tracker.samples
    np.testing.assert_allclose(out, p + v * (tracker.horizon * steps)[:, None], atol=1e-12)


def test_a_prediction_is_held_for_the_horizon_when_the_body_goes_unseen() -> None:
    """With no beam to clear them, each tick's points stay until that tick + horizon; then go."""
    tracker = MotionTracker(support=1, turns=False, cell=1e-6, coast=0.0)  # no thinning
    q = np.zeros(2)
    v = np.array([-1.0, 0.0])
    start = np.array([3.0, 0.0])
    for k in range(6):
        made = tracker.update([start + v * k * DT], q, k * DT, RADIUS)
    t5 = 5 * DT
    steps = np.arange(1, tracker.samples + 1) / tracker.samples
    last = start + v * t5 + v * (tracker.horizon * steps)[:, None]  # tick 5's own prediction
    np.testing.assert_allclose(made[: tracker.samples], last, atol=1e-12)
    for k in range(6, 40):  # the body is seen no more (it went into the blind sector)
        t = k * DT
        out = tracker.update(np.zeros((0, 2)), q, t, RADIUS)
        got = {tuple(np.round(p, 9)) for p in out}
        if t <= t5 + tracker.horizon + 1e-9:
            assert {tuple(np.round(p, 9)) for p in last} <= got
        # every point of each predicting tick j (3, 4, 5) while t_j + horizon >= t, nothing else
        expected = sum(tracker.samples for j in range(3, 6) if j * DT + tracker.horizon >= t - 1e-9)
        assert len(out) == expected, (k, len(out), expected)
    assert len(out) == 0


def test_a_passing_body_is_predicted_past_the_chair_for_the_whole_horizon() -> None:
    """Abeam, the gap over the closing speed is short; the way still runs to the horizon."""
    tracker = MotionTracker(support=1, turns=False, hold=False)
    q = np.zeros(2)
    v = np.array([-1.0, 0.0])
    start = np.array([0.75, 0.45])  # on y = 0.45, which misses the disc of 0.35
    for k in range(6):
        out = tracker.update([start + v * k * DT], q, k * DT, RADIUS)
    p = start + v * 5 * DT
    closing = float(-(v @ p) / math.hypot(*p))
    assert (math.hypot(*p) - RADIUS) / closing < tracker.horizon  # the old, shrunk horizon
    steps = np.arange(1, tracker.samples + 1) / tracker.samples
    np.testing.assert_allclose(out, p + v * (tracker.horizon * steps)[:, None], atol=1e-12)
    assert np.all(np.hypot(*out.T) > RADIUS)


def test_an_oblique_way_ends_where_it_meets_the_disc() -> None:
    """The way stops at the first root of |p + v·s| = radius: x = √(radius² − y²)."""
    tracker = MotionTracker(support=1, turns=False, hold=False)
    q = np.zeros(2)
    v = np.array([-1.0, 0.0])
    start = np.array([1.25, 0.2])
    for k in range(6):
        out = tracker.update([start + v * k * DT], q, k * DT, RADIUS)
    p = start + v * 5 * DT  # (1.0, 0.2)
    entry = math.sqrt(RADIUS**2 - 0.2**2)
    s_hit = p[0] - entry
    assert s_hit < tracker.horizon
    steps = np.arange(1, tracker.samples + 1) / tracker.samples
    np.testing.assert_allclose(out, p + v * (s_hit * steps)[:, None], atol=1e-12)
    np.testing.assert_allclose(out[-1], [entry, 0.2], atol=1e-12)


def _front_scan(ranges: float, fov: float = math.pi) -> Scan:
    """A laser at the origin facing +x over ``fov``, every beam reading ``ranges``."""
    angles = np.linspace(-fov / 2, fov / 2, 361 if fov <= math.pi else 721)
    return Scan(angles, np.full(len(angles), ranges), (0.0, 0.0, 0.0), 0.05, 8.0)


def _passing(tracker: MotionTracker, scan: Scan | None) -> list[NDArray[np.float64]]:
    """A body at (1.52, 0.45) walking at (−1, 0) m/s past a still chair at the origin facing +x.

    The laser (180° ahead) sees it while x > 0, i.e. up to tick 30; from tick 31 it is in
    the blind sector beside and behind the chair and gives no returns.
    """
    outs = []
    for k in range(50):
        x = 1.52 - k * DT
        pts = np.array([[x, 0.45]]) if x > 0.0 else np.zeros((0, 2))
        outs.append(tracker.update(pts, np.zeros(2), k * DT, RADIUS, scan=scan))
    return outs


def _could_be(tracker: MotionTracker, k: int) -> set[tuple[float, float]]:
    """Closed form of where the body of :func:`_passing` could be at tick k > 30, and unseen.

    Each tick j whose velocity is known (j >= 3, half the baseline) and that closes on q faster
    than ``min_speed`` predicts p_j + v·s for s = horizon·i/samples; the way misses the disc,
    so it runs the whole horizon; its points stay until t_j + horizon, and the laser's
    beams (+inf ahead) clear those ahead of the chair (x > 0).
    """
    out = set()
    steps = np.arange(1, tracker.samples + 1) / tracker.samples
    for j in range(3, 31):
        p = np.array([1.52 - j * DT, 0.45])
        if p[0] / math.hypot(*p) <= tracker.min_speed:  # the closing speed v·(q − p)/|q − p|
            continue
        if j * DT + tracker.horizon < k * DT - 1e-9:
            continue
        for s in tracker.horizon * steps:
            w = p + np.array([-s, 0.0])
            if w[0] < 0.0:
                out.add((round(float(w[0]), 9), round(float(w[1]), 9)))
    return out


def test_a_body_entering_the_blind_sector_stays_wherever_it_could_be_for_the_horizon() -> None:
    """Unseen, the body is held on every place its velocity takes it to, until the horizon.

    The true position p_last + v·(t − t_last) is among them at every tick until the last
    prediction's horizon has passed; then nothing is left (a body is not held for ever).
    """
    tracker = MotionTracker(support=1, turns=False, cell=1e-6)
    outs = _passing(tracker, _front_scan(math.inf))
    last = max(j for j in range(3, 31) if (1.52 - j * DT) / math.hypot(1.52 - j * DT, 0.45) > 0.25)
    assert last == 28
    for k in range(31, 50):
        got = {(round(float(a), 9), round(float(b), 9)) for a, b in outs[k]}
        assert got == _could_be(tracker, k), k
        if k * DT <= last * DT + tracker.horizon + 1e-9:
            true = (round(1.52 - k * DT, 9), 0.45)
            assert true in got, k
    assert len(outs[44]) and not len(outs[45])  # t_28 + horizon = t_44


def test_a_beam_that_passes_a_held_point_clears_it_and_an_invalid_one_does_not() -> None:
    none = MotionTracker(support=1, turns=False, cell=1e-6)
    unseen = _passing(none, None)
    assert len(unseen[40])

    def run(ranges: float) -> list[NDArray[np.float64]]:
        tracker = MotionTracker(support=1, turns=False, cell=1e-6)
        return _passing(tracker, _front_scan(ranges, fov=2 * math.pi - 1e-3))  # all round

    # every beam to +inf (nothing within range): the space is free, nothing stays held
    assert all(len(o) == 0 for o in run(math.inf)[31:])
    # NaN beams (invalid): unknown is not free; beams that end at 0.3 m, nearer than every
    # held point (|p| > 0.45 m): what lies behind an obstacle is not seen free either
    for ranges in (math.nan, 0.3):
        for a, b in zip(run(ranges), unseen, strict=True):
            np.testing.assert_array_equal(a, b)


def test_a_slow_body_whose_way_grazes_the_disc_counts_as_approaching() -> None:
    """Closing on q slower than ``min_speed``, but its way meets the grown disc within τ.

    A body at 0.3 m/s on y = 0.38 (between the disc, 0.35, and the disc grown by the margin,
    0.40): its way misses the disc, so it runs the whole horizon; it meets the grown disc at
    x = √(0.40² − 0.38²), which gives ``contact_time`` in closed form.
    """
    v = np.array([-0.3, 0.0])
    start = np.array([0.36 + 5 * DT * 0.3, 0.38])
    q = np.zeros(2)

    def run(margin: float) -> tuple[NDArray[np.float64], float]:
        tracker = MotionTracker(support=1, turns=False, hold=False, contact_margin=margin)
        for k in range(6):
            out = tracker.update([start + v * k * DT], q, k * DT, RADIUS)
        return out, tracker.contact_time

    p = start + v * 5 * DT
    assert float(-(v @ p) / math.hypot(*p)) < MotionTracker.min_speed  # too slow to close
    out, contact = run(0.05)
    steps = np.arange(1, MotionTracker.samples + 1) / MotionTracker.samples
    np.testing.assert_allclose(out, p + v * (MotionTracker.horizon * steps)[:, None], atol=1e-12)
    touch = (p[0] - math.sqrt((RADIUS + 0.05) ** 2 - 0.38**2)) / 0.3
    assert touch < MotionTracker.horizon
    assert contact == pytest.approx(touch, abs=1e-12)
    out, contact = run(0.0)  # without the margin it misses the disc and closes too slowly
    assert len(out) == 0 and contact == math.inf


def _walks_at(tracker: MotionTracker, scan: Scan | None) -> list[tuple[NDArray[np.float64], float]]:
    """A body at (1.5, 0) walking at (−0.5, 0) m/s toward a still chair, seen up to tick 5."""
    outs = []
    for k in range(40):
        pts = np.array([[1.5 - 0.5 * k * DT, 0.0]]) if k <= 5 else np.zeros((0, 2))
        out = tracker.update(pts, np.zeros(2), k * DT, RADIUS, scan=scan)
        outs.append((out, tracker.contact_time))
    return outs


def test_an_unseen_body_coasts_on_its_velocity_for_the_coast_time() -> None:
    """Unseen, the body is predicted again each tick from p₅ + v·(t − t₅), until t₅ + coast.

    Head-on at 0.5 m/s: the way runs to the disc (|x| = radius) or the horizon, and the body
    reaches the grown disc (radius + margin) after (x − radius − margin)/0.5 s (closed form).
    """
    tracker = MotionTracker(support=1, turns=False, hold=False)
    steps = np.arange(1, tracker.samples + 1) / tracker.samples
    outs = _walks_at(tracker, None)
    for k in range(6, 40):
        out, contact = outs[k]
        if k * DT > 5 * DT + tracker.coast + 1e-9:
            assert len(out) == 0 and contact == math.inf, k
            continue
        x = 1.5 - 0.5 * k * DT  # where the body is now, unseen
        tau = min(tracker.horizon, (x - RADIUS) / 0.5)
        way = np.column_stack([x - 0.5 * tau * steps, np.zeros(len(steps))])
        got = {tuple(np.round(p, 9)) for p in out}
        assert got == {tuple(np.round(p, 9)) for p in way}, k
        touch = (x - RADIUS - tracker.contact_margin) / 0.5
        expected = touch if touch <= tracker.horizon else math.inf
        assert contact == pytest.approx(expected, abs=1e-9), k
    assert any(c < math.inf for _, c in outs[6:36])  # it comes within the horizon unseen
    # without coasting the body is forgotten as soon as it is unseen
    bare = _walks_at(MotionTracker(support=1, turns=False, hold=False, coast=0.0), None)
    assert all(len(o) == 0 and c == math.inf for o, c in bare[6:])


def test_a_beam_that_passes_where_a_track_would_be_ends_it_and_an_invalid_one_does_not() -> None:
    tracker = MotionTracker(support=1, turns=False, hold=False)
    free = _walks_at(tracker, _front_scan(math.inf))  # nothing within range ahead: not there
    assert all(len(o) == 0 and c == math.inf for o, c in free[6:])
    for reading in (math.nan, 8.5):  # invalid, and a finite reading beyond range_max (8 m)
        tracker = MotionTracker(support=1, turns=False, hold=False)
        blind = _walks_at(tracker, _front_scan(reading))
        reference = _walks_at(MotionTracker(support=1, turns=False, hold=False), None)
        for (a, ca), (b, cb) in zip(blind, reference, strict=True):
            np.testing.assert_array_equal(a, b)
            assert ca == cb


def test_the_rows_forbid_moving_toward_every_place_the_unseen_body_could_be() -> None:
    """Brute force over u: no command the rows allow closes on any place faster than the barrier.

    The rows are the obstacle rows of the tracker's points (barrier α, c_min); the places are
    the closed form of :func:`_could_be`, built without the tracker.
    """
    alpha, c_min, delta = 2.0, 0.05, 0.5
    rows = ObstacleConstraint(ChairParams(radius=RADIUS), delta, alpha, c_min, sweep=0.0)
    tracker = MotionTracker(support=1, turns=False, cell=1e-6)
    outs = _passing(tracker, _front_scan(math.inf))
    grid = np.stack(np.meshgrid(*[np.linspace(-1.0, 1.0, 201)] * 2), axis=-1).reshape(-1, 2)
    checked = 0
    for k in range(31, 45):
        pts = outs[k]
        d = np.hypot(*pts.T)
        near = d - RADIUS < delta
        half = rows.rows_from(pts[near] / d[near, None], d[near] - RADIUS)
        assert half is not None
        allowed = grid[np.all(grid @ half.G.T <= half.h + 1e-12, axis=1)]
        assert len(allowed)  # moving away is allowed
        for place in _could_be(tracker, k):
            c = math.hypot(*place) - RADIUS
            if c >= delta:
                continue
            n = np.array(place) / math.hypot(*place)
            assert np.max(allowed @ n) <= alpha * (c - c_min) + 1e-9, (k, place)
            checked += 1
    assert checked > 20


def test_held_points_are_thinned_to_one_a_square_and_still_cover_the_way() -> None:
    """Successive predictions of one body overlap: one held point per square is enough."""
    thin = MotionTracker(support=1, coast=0.0)  # the held points alone
    full = MotionTracker(support=1, cell=1e-6, coast=0.0)
    q = np.zeros(2)
    v = np.array([-0.3, 0.05])
    start = np.array([2.0, -0.2])

    def squares(pts: NDArray[np.float64]) -> set[tuple[int, int]]:
        return {(int(a), int(b)) for a, b in np.floor(pts / thin.cell)}

    for k in range(30):
        p = np.array([start + v * k * DT])
        a, b = thin.update(p, q, k * DT, RADIUS), full.update(p, q, k * DT, RADIUS)
        now = thin._predict(p, thin.velocities, q, RADIUS, True)[0][:, :2] if k >= 3 else a[:0]
        np.testing.assert_array_equal(a[: len(now)], now)  # this tick's, exactly
        assert squares(a) == squares(b)  # the same squares covered as with every point held
        held = a[len(now) :]
        assert len(squares(held)) == len(held)  # one held point a square
        assert not squares(held) & squares(now)  # and none where this tick's reach
    assert len(a) < len(b) / 2


@pytest.mark.parametrize("v", [(1.0, 0.0), (0.0, 1.0), (0.6, -0.6)])
def test_a_body_moving_any_way_may_turn_toward_the_chair(v: tuple[float, float]) -> None:
    """With ``turns``, points on the straight way to q at the body's speed, for τ."""
    tracker = MotionTracker(support=1, hold=False)
    q = np.zeros(2)
    start = np.array([2.0, 0.0])
    for k in range(6):
        out = tracker.update([start + np.array(v) * k * DT], q, k * DT, RADIUS)
    p = start + np.array(v) * 5 * DT
    speed = math.hypot(*v)
    tau = min(tracker.horizon, (math.hypot(*p) - RADIUS) / speed)
    steps = np.arange(1, tracker.samples + 1) / tracker.samples
    toward = p + (-p / math.hypot(*p)) * (speed * tau * steps)[:, None]
    np.testing.assert_allclose(out[-tracker.samples :], toward, atol=1e-9)
    assert np.hypot(*out[-1]) >= RADIUS - 1e-9


def test_a_static_wall_under_range_noise_from_a_moving_chair_gives_nothing() -> None:
    rng = np.random.default_rng(1)
    tracker = MotionTracker()
    xs = np.arange(-20.0, 60.0, 0.01)
    speeds = []
    for k in range(1000):
        q = np.array([0.8 * k * DT, 0.0])  # driving along the wall at 0.8 m/s
        # a wall 0.9 m to the left, seen by 1° beams from q
        ang = np.radians(np.arange(1.0, 180.0, 1.0))
        hits = q + np.stack([0.9 / np.tan(ang), np.full(len(ang), 0.9)], axis=1)
        hits = hits[np.abs(hits[:, 0] - q[0]) < 3.0]
        assert xs[0] < hits[:, 0].min()
        out = tracker.update(_noisy(hits, q, rng), q, k * DT, RADIUS)
        assert len(out) == 0, f"tick {k}"
        speeds.append(np.nanmax(np.hypot(*tracker.velocities.T)) if k > 5 else 0.0)
    assert max(speeds) < tracker.min_speed  # the noise floor lies below the threshold


def test_a_translating_circle_is_seen_to_close_and_a_still_one_is_not() -> None:
    rng = np.random.default_rng(2)
    moving, still = MotionTracker(), MotionTracker()
    centre0 = np.array([3.0, 0.6])
    v = np.array([-1.2, -0.3])
    closing = []
    for k in range(30):
        t = k * DT
        q = np.array([0.5 * t, 0.0])  # the chair drives on at 0.5 m/s
        c = centre0 + v * t
        seen = _noisy(_ray_circle(q, 0.0, c, 0.25), q, rng)
        out = moving.update(seen, q, t, RADIUS)
        pts = _noisy(_ray_circle(q, 0.0, np.array([2.5, -0.8]), 0.3), q, rng)
        assert len(still.update(pts, q, t, RADIUS)) == 0
        if k >= 3:
            assert len(out) > 0
            e = (q - c) / np.hypot(*(q - c))
            front = int(np.argmin(np.hypot(*(seen - q).T)))  # the return nearest the chair
            closing.append(float(moving.velocities[front] @ e) / float(v @ e))
    # the part of the motion toward the chair, within 25 % (median over the ticks)
    assert abs(float(np.median(closing)) - 1.0) < 0.25


def test_a_body_walking_past_a_still_one_keeps_its_own_velocity() -> None:
    rng = np.random.default_rng(3)
    tracker = MotionTracker(turns=False, hold=False, coast=0.0)  # this tick's predictions only
    q = np.zeros(2)
    for k in range(12):
        t = k * DT
        person = _ray_circle(q, 0.0, np.array([1.8 - 1.0 * t, 0.45]), 0.25)
        post = _ray_circle(q, 0.0, np.array([1.6, 0.0]), 0.12)  # 0.1 m from the walker's side
        pts = _noisy(np.vstack([person, post]), q, rng)
        out = tracker.update(pts, q, t, RADIUS)
    assert len(out) > 0
    assert len(out) <= tracker.samples * len(person)


def test_a_segment_moving_across_itself_shows_only_that_motion() -> None:
    """Of a rigid segment only the motion across it is observable: v_est = (v·n) n."""
    tracker = MotionTracker(turns=False, hold=False)
    q = np.zeros(2)
    v = np.array([-1.0, 0.2])
    segment = np.stack([np.full(11, 2.0), np.linspace(-0.1, 0.1, 11)], axis=1)  # along y
    for k in range(6):
        out = tracker.update(segment + v * k * DT, q, k * DT, RADIUS)
    np.testing.assert_allclose(tracker.velocities, [[-1.0, 0.0]] * 11, atol=1e-9)
    p = segment + v * 5 * DT
    ahead = p + np.array([-tracker.horizon, 0.0])
    np.testing.assert_allclose(out[tracker.samples - 1 :: tracker.samples], ahead, atol=1e-9)


def test_a_lone_return_is_not_a_body() -> None:
    tracker = MotionTracker()
    outs = [tracker.update([[2.0 - k * DT, 0.0]], np.zeros(2), k * DT, RADIUS) for k in range(8)]
    assert all(len(o) == 0 for o in outs) and np.isnan(tracker.velocities).all()


def test_time_going_back_starts_again_and_memory_is_bounded() -> None:
    tracker = MotionTracker(support=1, turns=False, hold=False)
    q = np.zeros(2)
    for k in range(500):
        tracker.update([[2.0, 0.01 * k]], q, k * DT, RADIUS)
        assert len(tracker._scans) <= math.ceil(tracker.baseline / DT) + 1
    tracker.update([[2.0, 0.0]], q, 0.0, RADIUS)
    assert len(tracker._scans) == 1
    out = tracker.update([[np.nan, 0.0], [2.0, np.inf], [9.0, 0.0]], q, DT, RADIUS)
    assert len(out) == 0 and tracker.velocities.shape == (0, 2)


@pytest.mark.parametrize(
    "kwargs",
    [{"horizon": 0.0}, {"baseline": math.nan}, {"min_speed": -1.0}, {"samples": 0}, {"support": 0}],
)
def test_bad_parameters_name_themselves(kwargs: dict[str, float]) -> None:
    with pytest.raises(InputError, match=next(iter(kwargs))):
        MotionTracker(**kwargs)  # type: ignore[arg-type]


def test_bad_inputs_raise_and_value_faults_give_nothing() -> None:
    tracker = MotionTracker(support=1, turns=False, hold=False)
    with pytest.raises(InputError, match="points"):
        tracker.update(np.zeros((4, 3)), np.zeros(2), 0.0, RADIUS)  # never re-paired
    with pytest.raises(InputError, match="q"):
        tracker.update(np.zeros((1, 2)), np.zeros(3), 0.0, RADIUS)
    for k in range(4):
        tracker.update([[2.0 - k * DT, 0.0]], np.zeros(2), k * DT, RADIUS)
    assert len(tracker.update([[1.8, 0.0]], [np.nan, 0.0], 4 * DT, RADIUS)) == 0
    assert len(tracker._scans) == 0  # a lost pose starts again


def _head_on(tracked: bool) -> dict[str, object]:
    """A careless user drives at an inattentive person who walks straight at the chair."""
    occ = np.zeros((80, 240), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    grid = OccupancyGrid(occ, resolution=0.05)
    crowd = Crowd(
        [Person((9.0, 2.0), ((0.5, 2.0),), speed=1.2, start_time=1.0, attentive=False)], grid
    )
    chair = ChairParams()
    sim = Simulator(
        World(grid, crowd.obstacles),
        make_coordinator(COORDINATORS["qp-nomap"], chair),
        (1.0, 2.0, 0.0),
        None,
        Careless(target=(11.0, 2.0)),
        chair,
        duration=10.0,
        people=crowd,
        tracker=MotionTracker() if tracked else None,
    )
    return sim.run(seed=0).metrics


def test_with_the_tracker_a_walker_head_on_strikes_a_chair_that_has_stopped() -> None:
    untracked = _head_on(False)
    assert untracked["collisions_at_fault"] == 1  # the rows alone treat the walker as still
    tracked = _head_on(True)
    assert tracked["collisions_at_fault"] == 0
    assert tracked["collisions_struck"] == 1


def test_the_way_of_a_body_is_met_against_a_chair_that_brakes_now() -> None:
    """``braking_entry`` against a brute-force walk of the braking chair, 0.1 ms a step.

    The chair's centre brakes along u at ``decel`` until it stops, the body goes straight on;
    the first time they are within the radius agrees with the dense walk to the chords'
    error.  With u = 0 it is :func:`entry` (cut at the horizon).
    """
    rng = np.random.default_rng(11)
    horizon, decel, radius = 0.8, 1.0, 0.4
    s = np.arange(0.0, horizon + 1e-12, 1e-4)
    met = 0
    for _ in range(300):
        p = rng.uniform(-1.2, 1.2, 2)
        v = rng.uniform(-1.5, 1.5, 2)
        u = rng.uniform(-0.8, 0.8, 2)
        stop = math.hypot(*u) / decel
        sigma = np.minimum(s, stop)
        q = (sigma - sigma**2 / (2.0 * stop))[:, None] * u
        gap = np.hypot(*(p + v * s[:, None] - q).T)
        inside = np.flatnonzero(gap <= radius)
        want = s[inside[0]] if len(inside) else math.inf
        got = float(braking_entry(-p.reshape(1, 2), v.reshape(1, 2), u, decel, radius, horizon)[0])
        if math.isinf(want):
            assert math.isinf(got) or got > horizon - 1e-3, (p, v, u, got)
        else:
            met += 1
            assert got == pytest.approx(want, abs=2e-3), (p, v, u, got, want)
    assert met > 50
    p, v = rng.uniform(-2.0, 2.0, (50, 2)), rng.uniform(-1.5, 1.5, (50, 2))
    still = braking_entry(-p, v, np.zeros(2), decel, radius, horizon)
    ref = entry(-p, v, radius)
    np.testing.assert_array_equal(still, np.where(ref <= horizon, ref, np.inf))


def test_a_body_crossing_ahead_is_closing_on_a_chair_that_drives_toward_its_way() -> None:
    """A walker crossing 0.65 m ahead at 0.6 m/s misses a standing chair but not a driving one.

    Standing, the walker's way passes 0.65 m from q, outside the disc grown by the margin
    (0.40 m), and it closes on q at 0.22 m/s, under ``min_speed``: nothing.  Driving at 0.8 m/s
    toward the way, the chair that brakes now still covers 0.32 m and meets the walker:
    ``contact_time`` is finite and the walker is predicted.
    """
    q = np.zeros(2)
    v = np.array([0.0, -0.6])
    start = np.array([0.65, 0.25 + 5 * DT * 0.6])

    def run(velocity: NDArray[np.float64] | None) -> tuple[int, float]:
        tracker = MotionTracker(support=1, turns=False, hold=False)
        for k in range(6):
            out = tracker.update([start + v * k * DT], q, k * DT, RADIUS, velocity=velocity)
        return len(out), tracker.contact_time

    assert run(None) == (0, math.inf)
    assert run(np.zeros(2)) == (0, math.inf)
    n, contact = run(np.array([0.8, 0.0]))
    p = start + v * 5 * DT
    want = float(
        braking_entry(
            (q - p).reshape(1, 2), v.reshape(1, 2), np.array([0.8, 0.0]), 1.0, RADIUS + 0.05, 0.8
        )[0]
    )
    assert n > 0 and math.isfinite(contact) and contact == pytest.approx(want, abs=1e-12)


def test_the_returns_in_reach_are_the_finite_ones_within_reach_in_order() -> None:
    """``in_reach`` against numpy's filter: finite rows, then np.hypot to q within reach."""
    rng = np.random.default_rng(23)
    for _ in range(50):
        pts = rng.uniform(-5.0, 5.0, (int(rng.integers(0, 60)), 2))
        if len(pts):
            pts[rng.integers(0, len(pts), 3)] = [np.nan, 1.0]
            pts[rng.integers(0, len(pts), 2)] = [0.5, np.inf]
        q = rng.uniform(-1.0, 1.0, 2)
        finite = pts[np.all(np.isfinite(pts), axis=1)]
        want = finite[np.hypot(*(finite - q).T) <= 3.0]
        got = in_reach(pts, float(q[0]), float(q[1]), 3.0)
        assert got.shape == want.shape
        np.testing.assert_array_equal(got, want)
