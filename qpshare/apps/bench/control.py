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

__all__ = ["bench_behaviours", "bench_tick"]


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


def bench_tick(scenario: str = "paper_room", seed: int = 0, runs: int = 5) -> dict[str, float]:
    """The whole control tick of a scenario, broken into its parts (seconds).

    Each figure is the median over ``runs`` episodes of the per-episode median, so one noisy
    stretch of a shared machine does not decide it.

    Sensing is the laser, the IR and the return memory; gradient is ∇φ and φ at q; building is
    the tick builder and the QP's rows; solving is the rest of the coordinator's decision.

    Args:
        scenario: Built-in scenario name.
        seed: Seed.
        runs: Episodes to take the median over.

    Returns:
        Median seconds: ``sensing``, ``gradient``, ``building``, ``solving``, ``whole tick``
        (what a chair runs each tick: sensing, ∇φ, the user's stick, the tick builder and the
        coordinator's decision, timed as one block by the simulator) and ``simulator step``
        (one ``Simulator.step``: the whole tick plus the motor limits, integration, collision
        test and the metrics of the log), and ``ticks`` per episode.
    """
    per_run = [_tick_parts(scenario, seed) for _ in range(runs)]
    return {k: statistics.median(r[k] for r in per_run) for k in per_run[0]}


def _tick_parts(scenario: str, seed: int) -> dict[str, float]:
    from qpshare.control.coordinators import QPCoordinator
    from qpshare.sim.scenarios import load_scenario

    sim = load_scenario(scenario).simulator()
    ticks: list[Tick] = []
    inner = sim.coordinator

    class _Recorder:
        delta = getattr(inner, "delta", 0.5)

        def decide(self, tick: Tick) -> Any:
            ticks.append(tick)
            return inner.decide(tick)

    sim.coordinator = _Recorder()
    sim.reset(seed)
    steps = []
    while not sim.done:
        t0 = time.perf_counter()
        sim.step()
        steps.append(time.perf_counter() - t0)
    log = sim.log()
    qp = inner if isinstance(inner, QPCoordinator) else QPCoordinator()
    build = time_call_each(qp.build, ticks)
    decide = time_call_each(qp.decide, ticks)
    from qpshare.control.builder import build_tick

    def rebuild(t: Tick) -> object:
        return build_tick(
            q=t.q,
            theta=t.theta,
            chair=sim.chair,
            gradient=t.grad_phi,
            returns=t.obstacles,
            nu_prev=t.nu_prev,
        )

    builder = time_call_each(rebuild, ticks)
    return {
        "sensing": float(np.median(log["t_sense"])),
        "gradient": float(np.median(log["t_gradient"])),
        "building": statistics.median(builder) + statistics.median(build),
        "solving": max(0.0, statistics.median(decide) - statistics.median(build)),
        "whole tick": float(np.median(log["t_sense"] + log["t_gradient"] + log["t_decide"])),
        "simulator step": statistics.median(steps),
        "ticks": float(len(steps)),
    }
