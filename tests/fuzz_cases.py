"""Raw control inputs an adversary would hand over, and what must hold of the decisions on them.

Shared by ``tests/test_safety_properties.py`` (a few thousand examples) and
``experiments/safety_fuzz.py`` (the long mode, 10⁵ and more).  :func:`raw_inputs` draws the
arguments of :func:`~qpshare.control.builder.build_tick` and the scans, from plausible to absurd
(NaN, ±inf, 1e308, denormals, wrong shapes, stale stamps); :func:`check` builds the tick, lets
every named coordinator decide, and asserts the invariants of issue 11:

- nothing raises but :class:`~qpshare.errors.InputError` (and that only from a programming
  error: a wrong shape, a bad ``dt``, ``time`` or ``goal_speed``);
- every command is finite; a fault stops the chair with ``Mode.FAULT``;
- no command moves toward unknown space;
- a QP decision with ``status="optimal"`` is within every hard row it did not relax, and
  within the chair's speed and acceleration limits when they are rows;
- what the motor controller executes (:func:`~qpshare.control.chair.apply_limits`) is finite and
  within the chair's limits.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from hypothesis import strategies as st

from qpshare.control.builder import build_tick
from qpshare.control.chair import ChairParams, J_inv, apply_limits
from qpshare.control.coordinators import Coordinator, QPCoordinator
from qpshare.control.scan import Scan
from qpshare.control.solvers import check_answer
from qpshare.control.tick import Mode, Tick
from qpshare.errors import InputError
from qpshare.sim.scenarios import COORDINATORS, make_coordinator

CHAIR = ChairParams()
SPECIAL = [math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, -1e-310, 0.0, 1e-300, 1e150]


def coordinators() -> dict[str, Coordinator]:
    """A fresh coordinator of every named setting."""
    return {name: make_coordinator(dict(spec), CHAIR) for name, spec in COORDINATORS.items()}


class _Draw:
    """Hypothesis draws the values; a generator it seeds makes the choices, at exact rates.

    (Hypothesis favours the ends of a range, so ``integers(0, 99) < 4`` is true far more often
    than in 4 cases of 100.)
    """

    def __init__(self, draw: st.DrawFn) -> None:
        self.draw = draw
        self.rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))

    def chance(self, p: float) -> bool:
        return bool(self.rng.random() < p)

    def pick(self, options: list[Any]) -> Any:
        return options[int(self.rng.integers(0, len(options)))]

    def value(self, plain: st.SearchStrategy[float], odd: float = 0.04) -> float:
        """A plain value, or with probability ``odd`` a special one or any double at all."""
        if self.chance(odd):
            return (
                self.draw(st.sampled_from(SPECIAL)) if self.chance(0.5) else self.draw(st.floats())
            )
        return self.draw(plain)

    def pair(self, plain: st.SearchStrategy[float], odd: float = 0.04) -> tuple[float, float]:
        return (self.value(plain, odd), self.value(plain, odd))


@dataclass
class ScanSpec:
    """A scan to build inside :func:`check` (so that a malformed one raises there)."""

    angles: Any
    ranges: Any
    origin: Any
    range_min: Any
    range_max: Any
    stamp: Any


def _scan(d: _Draw, qx: float, qy: float, t: float) -> ScanSpec:
    rng = d.rng
    n = d.pick([1, 2, 5, 13, 37, 61, 181])
    fov = d.pick([math.pi, 2.0 * math.pi, math.radians(30.0)])
    angles: Any = np.linspace(-0.5 * fov, 0.5 * fov, n)
    range_min, range_max = d.pick([(0.05, 8.0), (0.1, 0.8), (0.0, math.inf)])
    ranges: Any = rng.uniform(d.pick([0.0, 0.2, 0.5]), d.pick([0.7, 1.5, 3.0, 10.0]), n)
    if d.chance(0.9):
        ranges[ranges >= range_max] = math.inf  # what a REP 117 driver sends
    for value in (math.nan, math.inf, -math.inf, range_max, range_min, -1.0):
        if d.chance(0.15):
            ranges[rng.random(n) < d.pick([0.02, 0.1, 0.5, 1.0])] = value
    if d.chance(0.3):  # a blind run of beams
        i = int(rng.integers(0, n))
        ranges[i : i + int(rng.integers(1, n // 2 + 2))] = math.nan
    if d.chance(0.01):
        angles = angles[:-1]  # mismatched angles and ranges: a programming error
    elif d.chance(0.01):
        ranges = ranges.reshape(-1, 1)
    elif d.chance(0.01):
        range_min = -1.0
    offset = d.pick([0.2, -0.25, 0.0, 0.34, 1.0])
    heading = d.draw(st.floats(-4.0, 4.0))
    origin: Any = (qx + offset * math.cos(heading), qy + offset * math.sin(heading), heading)
    if d.chance(0.02):
        origin = (d.value(st.floats(-5.0, 5.0), 1.0), qy, 0.0)
    stamp = t - d.value(st.floats(0.0, 0.35), 0.03)
    return ScanSpec(angles, ranges, origin, range_min, range_max, stamp)


@st.composite
def raw_inputs(draw: st.DrawFn) -> dict[str, Any]:
    """The keyword arguments of build_tick (scans as :class:`ScanSpec`), plausible to absurd."""
    d = _Draw(draw)
    t = draw(st.floats(0.0, 1e4))
    q = d.pair(st.floats(-50.0, 50.0), 0.01)
    qx, qy = (v if math.isfinite(v) else 0.0 for v in q)
    kw: dict[str, Any] = {
        "q": q,
        "theta": d.value(st.floats(-7.0, 7.0), 0.01),
        "chair": CHAIR,
        "time": t,
    }
    if d.chance(0.7):
        kw["stick"] = d.pair(st.floats(-1.2, 1.2))
        if d.chance(0.5):
            kw["stick_stamp"] = t - d.value(st.floats(0.0, 0.6))
    if d.chance(0.6):
        kw["gradient"] = d.pair(st.floats(-3.0, 3.0), 0.1)
    if d.chance(0.25):
        kw["goal_speed"] = d.value(st.floats(0.0, 1.5), 0.05)
    if d.chance(0.6):
        rng = d.rng
        k = int(rng.integers(0, 41))
        bearing = rng.uniform(-math.pi, math.pi, k) * d.pick([1.0, 0.1])
        dist = rng.uniform(d.pick([0.0, 0.36, 0.4]), d.pick([0.5, 0.9, 1.5]), k)
        pts = np.stack([qx + dist * np.cos(bearing), qy + dist * np.sin(bearing)], axis=1)
        if k and d.chance(0.1):
            pts[int(rng.integers(0, k)), int(rng.integers(0, 2))] = draw(st.sampled_from(SPECIAL))
        if d.chance(0.01):
            pts = np.zeros((k, 3))  # N×3 returns: a programming error
        kw["returns"] = pts
    if d.chance(0.75):
        kw["scans"] = [_scan(d, qx, qy, t) for _ in range(d.pick([1, 2]))]
    kw["nu_prev"] = d.pair(st.floats(-1.0, 1.0), 0.01)
    if d.chance(0.1):  # a tracker's time to contact: finite or NaN stops the chair
        kw["contact_time"] = d.value(st.floats(0.0, 1.0), 0.2)
    if d.chance(0.7):
        kw["dt"] = 0.05
    elif d.chance(0.95):
        kw["dt"] = draw(st.floats(1e-4, 0.5))
    else:
        kw["dt"] = draw(st.sampled_from([0.0, -0.05, math.nan]))
    return kw


@dataclass
class Stats:
    """Counts and timings over many cases, for the long mode's figure."""

    cases: int = 0
    outcomes: Counter[str] = field(default_factory=Counter)
    modes: Counter[str] = field(default_factory=Counter)
    flags: Counter[str] = field(default_factory=Counter)
    fallbacks: Counter[str] = field(default_factory=Counter)
    times: dict[str, list[float]] = field(default_factory=dict)


def _make_scans(specs: list[ScanSpec]) -> list[Scan]:
    return [
        Scan(s.angles, s.ranges, s.origin, s.range_min, s.range_max, stamp=s.stamp) for s in specs
    ]


def check(kw: dict[str, Any], coords: dict[str, Coordinator], stats: Stats | None = None) -> None:
    """Build the tick and let every coordinator decide; assert the module's invariants."""
    kw = dict(kw)
    try:
        if "scans" in kw:
            kw["scans"] = _make_scans(kw["scans"])
        tick = build_tick(**kw)
    except InputError:
        if stats is not None:
            stats.cases += 1
            stats.outcomes["InputError"] += 1
        return
    if stats is not None:
        stats.cases += 1
        stats.outcomes["fault" if tick.faults else "tick"] += 1
        stats.flags.update(tick.flags)
    for name, c in coords.items():
        t0 = time.perf_counter()
        d = c.decide(tick)
        elapsed = time.perf_counter() - t0
        if stats is not None:
            stats.modes[d.mode.value] += 1
            stats.times.setdefault(name, []).append(elapsed)
            if d.solver.fallback:
                stats.fallbacks[d.solver.fallback.split(" (")[0].split(":")[0]] += 1
        _invariants(name, c, tick, d.u, d.nu, d.mode, d.solver.status, d.solver.relaxed)


def _invariants(
    name: str,
    c: Coordinator,
    tick: Tick,
    u: np.ndarray,
    nu: np.ndarray,
    mode: Mode,
    status: str,
    relaxed: tuple[str, ...],
) -> None:
    where = f"{name}: u={u}, mode={mode}, status={status}, flags={tick.flags}"
    assert u.shape == (2,) and nu.shape == (2,), where
    assert np.all(np.isfinite(u)) and np.all(np.isfinite(nu)), where
    if tick.faults:
        assert mode == Mode.FAULT and not np.any(u) and not np.any(nu), where
    else:
        assert mode != Mode.FAULT, where
    if len(tick.unknown):
        assert np.all(tick.unknown @ u <= 1e-9), where
    if status == "optimal" and isinstance(c, QPCoordinator):
        rows = c.build(tick).rows
        if len(rows):
            keep = rows.weight == np.inf
            if relaxed:
                keep &= ~np.isin(np.asarray(rows.labels), relaxed)
            problem = check_answer(u, rows.G[keep], rows.h[keep])
            assert not problem, f"{where}: {problem}"
        if c.speed_limits:
            v, w = J_inv(tick.theta, CHAIR.d) @ u
            assert abs(v) <= CHAIR.v_max * (1 + 1e-6) + 1e-9, where
            assert abs(w) <= CHAIR.omega_max * (1 + 1e-6) + 1e-9, where
            if "acceleration" not in relaxed:
                pv, pw = tick.nu_prev
                assert abs(v - pv) <= CHAIR.a_max * tick.dt + 1e-6 * (1 + abs(pv)), where
                assert abs(w - pw) <= CHAIR.alpha_max * tick.dt + 1e-6 * (1 + abs(pw)), where
    executed = apply_limits(nu, tick.nu_prev, CHAIR, tick.dt)
    assert np.all(np.isfinite(executed)), where
    assert abs(executed[0]) <= CHAIR.v_max and abs(executed[1]) <= CHAIR.omega_max, where
