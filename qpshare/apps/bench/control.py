"""Behaviour rows, decisions with behaviours and the whole control tick."""

from __future__ import annotations

import math
import statistics
import time
from typing import Any

import numpy as np

from qpshare.apps.bench.cases import random_tick
from qpshare.apps.bench.timing import time_call_each
from qpshare.control.tick import Tick

__all__ = ["TICK_PARTS", "bench_behaviours", "bench_tick", "tick_report"]


def bench_behaviours(n: int = 2000, seed: int = 2) -> dict[str, float]:
    """What behaviours cost per tick, on the same random ticks.

    Rows of a :class:`~qpshare.control.behaviours.DistanceBand` written by hand and symbolically,
    the generated CasADi function called the ordinary way (the baseline for the buffer interface the
    symbolic form uses), and whole decisions of the QP with and without the three behaviours (the
    band, a formation slot and corridor centering).  First, the user, tick and decision part of a
    control tick (``t_decide`` of the log) in the built-in group scenarios, with and without their
    behaviours.

    Args:
        n: Number of ticks.
        seed: Seed.

    Returns:
        Median seconds per call, by what was timed.
    """
    from qpshare.control.behaviours import CorridorCentering, DistanceBand, Formation
    from qpshare.control.coordinators import QPCoordinator
    from qpshare.control.tick import Agent

    rng = np.random.default_rng(seed)
    ticks = []
    for _ in range(n):
        t = random_tick(rng)
        h = np.array([math.cos(t.theta), math.sin(t.theta)])
        side = np.array([-h[1], h[0]])
        s = np.linspace(-1.5, 1.5, 30)[:, None]
        walls = np.vstack([t.q + s * h + 0.9 * side, t.q + s * h - 0.9 * side])
        agents = (
            Agent("carer", t.q + rng.uniform(-2, 2, 2), rng.normal(0, 0.5, 2)),
            Agent("leader", t.q + rng.uniform(-2, 2, 2), rng.normal(0, 0.5, 2), 0.3, 0.1),
        )
        ticks.append(
            Tick(
                t.q,
                t.theta,
                t.u_h,
                t.grad_phi,
                np.vstack([t.obstacles, walls]),
                t.nu_prev,
                agents=agents,
            )
        )
    band = DistanceBand("carer", 0.9, 2.0)
    symbolic = band.symbolic()
    behaviours = (band, Formation("leader", (-1.1, -0.45)), CorridorCentering())
    plain = QPCoordinator(stop_rule="none", barrier_gain=1.5, speed_limits=True)
    with_b = QPCoordinator(
        stop_rule="none", barrier_gain=1.5, speed_limits=True, behaviours=behaviours
    )
    sym_b = QPCoordinator(
        stop_rule="none",
        barrier_gain=1.5,
        speed_limits=True,
        behaviours=tuple(b.symbolic() for b in behaviours),
    )
    f = symbolic.function

    def ordinary_call(tick: Tick) -> object:
        p, p_dot = band.parameters(tick)  # type: ignore[misc]
        return [np.asarray(v) for v in f(tick.q, p, p_dot)]

    from qpshare.sim.fleet import Fleet
    from qpshare.sim.groups import doorway_formation, follow_companion

    out = {}
    scenes: list[tuple[str, Fleet]] = [
        ("closed loop, follow, band on", follow_companion("paper_room")),
        ("closed loop, follow, band off", follow_companion("paper_room", band=False)),
        ("closed loop, doorway, behaviours on", doorway_formation()),
        ("closed loop, doorway, behaviours off", doorway_formation(formation=False)),
    ]
    for name, fleet in scenes:
        run = fleet.run(seed)
        out[name] = statistics.median(
            float(t) for ep in run.episodes.values() for t in ep.log["t_decide"]
        )
    for name, fn in (
        ("band rows, hand-written", band.rows),
        ("band rows, symbolic (buffer)", symbolic.rows),
        ("band function, ordinary CasADi call", ordinary_call),
        ("decision, no behaviours", plain.decide),
        ("decision, 3 behaviours hand-written", with_b.decide),
        ("decision, 3 behaviours symbolic", sym_b.decide),
    ):
        fn(ticks[0])
        out[name] = statistics.median(time_call_each(fn, ticks))
    return out


class _Timed:
    """Forwards everything to an object, timing calls of one method into a list [s]."""

    def __init__(self, inner: Any, method: str, into: list[float]) -> None:
        self._inner, self._method, self._into = inner, method, into

    def __getattr__(self, name: str) -> Any:
        attr = getattr(self._inner, name)
        if name != self._method:
            return attr
        into = self._into

        def timed(*args: Any, **kwargs: Any) -> Any:
            t0 = time.perf_counter()
            out = attr(*args, **kwargs)
            into.append(time.perf_counter() - t0)
            return out

        return timed


TICK_PARTS = (
    "laser",
    "IR",
    "mapping layer",
    "memory",
    "gradient",
    "tick builder",
    "decision",
)
"""The parts of a control tick that :func:`bench_tick` times (the first two are simulated)."""


def bench_tick(scenario: str = "paper_room", seed: int = 0, runs: int = 5) -> dict[str, float]:
    """The whole control tick of a scenario, its parts, p50 and p99 over ``runs`` episodes [s].

    Episodes have seeds ``seed`` to ``seed + runs - 1``; every figure pools their ticks.  The
    whole tick is what a chair runs each tick and the simulator times as three blocks (the
    ``t_sense``, ``t_gradient`` and ``t_decide`` columns): the simulated laser and IR, the
    mapping layer and the return memory, ∇φ, the user's stick, the tick builder (which reads the
    scans: returns, unknown sectors, faults) and the coordinator's decision.  It is measured on
    episodes run as they are; the parts on the same episodes run again with a timer around each
    (``laser`` and ``IR``: the simulated sensors; ``mapping layer``: the planner's update and
    squares; ``memory``; ``gradient``: ∇φ and φ at q; ``tick builder``: ``build_tick``;
    ``decision``: ``coordinator.decide``).  ``sum of parts`` is the sum of the parts' medians;
    ``control tick`` is the whole tick without the simulated laser and IR.

    Args:
        scenario: Built-in scenario name.
        seed: Seed of the first episode.
        runs: Episodes (at least 5 for the issue's figures).

    Returns:
        ``"NAME p50"`` and ``"NAME p99"`` for each part, ``whole tick``, ``control tick`` and
        ``simulator step``, ``sum of parts p50``, and ``ticks`` (all episodes together).
    """
    from qpshare.sim import simulator as simmod
    from qpshare.sim.scenarios import load_scenario

    whole: list[float] = []
    control: list[float] = []
    steps: list[float] = []
    parts: dict[str, list[float]] = {k: [] for k in TICK_PARTS}
    for k in range(runs):
        sim = load_scenario(scenario).simulator()
        steps.extend(_episode(sim, seed + k))
        log = sim.log()
        whole.extend(log["t_sense"] + log["t_gradient"] + log["t_decide"])
        # the same episode again, each part timed
        sim.laser = _Timed(sim.laser, "scan", parts["laser"])  # type: ignore[assignment]
        sim.ir = _Timed(sim.ir, "scan", parts["IR"])  # type: ignore[assignment]
        update: list[float] = []
        squares: list[float] = []
        if sim.planner is not None:
            planner = _Timed(_Timed(sim.planner, "update", update), "squares", squares)
            sim.planner = planner  # type: ignore[assignment]
        if sim.memory is not None:
            sim.memory = _Timed(sim.memory, "update", parts["memory"])  # type: ignore[assignment]
        sim.coordinator = _Timed(sim.coordinator, "decide", parts["decision"])
        build = vars(simmod)["build_tick"]
        n_laser = len(parts["laser"])
        try:
            simmod.__dict__["build_tick"] = _Timed(
                simmod, "build_tick", parts["tick builder"]
            ).build_tick
            _episode(sim, seed + k)
        finally:
            simmod.__dict__["build_tick"] = build
        log = sim.log()
        parts["gradient"].extend(log["t_gradient"])
        n = len(log["t_gradient"])
        if update:
            parts["mapping layer"].extend(np.asarray(update) + np.asarray(squares))
        sensors = np.asarray(parts["laser"][n_laser:]) + np.asarray(parts["IR"][-n:])
        control.extend((log["t_sense"] + log["t_gradient"] + log["t_decide"]) - sensors)
    out: dict[str, float] = {}
    for name, values in (*parts.items(), ("whole tick", whole), ("control tick", control)):
        out[f"{name} p50"] = float(np.median(values)) if values else 0.0
        out[f"{name} p99"] = float(np.percentile(values, 99)) if values else 0.0
    out["sum of parts p50"] = sum(out[f"{k} p50"] for k in TICK_PARTS)
    out["simulator step p50"] = float(np.median(steps))
    out["simulator step p99"] = float(np.percentile(steps, 99))
    out["ticks"] = float(len(whole))
    return out


def _episode(sim: Any, seed: int) -> list[float]:
    """Run one episode; the time of each step [s]."""
    sim.reset(seed)
    steps = []
    while not sim.done:
        t0 = time.perf_counter()
        sim.step()
        steps.append(time.perf_counter() - t0)
    return steps


def tick_report(figures: dict[str, float], scenario: str) -> str:
    """What ``qpshare bench tick`` prints of :func:`bench_tick`."""
    lines = [
        f"one control tick of {scenario} ({int(figures['ticks'])} ticks, µs; "
        "target whole tick <= 100 p50, <= 250 p99):",
        f"  {'part':22s} {'p50':>8s} {'p99':>8s}",
    ]
    for name in (*TICK_PARTS, "whole tick", "control tick", "simulator step"):
        lines.append(
            f"  {name:22s} {figures[name + ' p50'] * 1e6:8.1f} {figures[name + ' p99'] * 1e6:8.1f}"
        )
    lines.append(f"  {'sum of parts':22s} {figures['sum of parts p50'] * 1e6:8.1f}")
    return "\n".join(lines)
