"""The QP backends and the coordinators' decisions."""

from __future__ import annotations

import math
import statistics
import time
from dataclasses import dataclass

import numpy as np

from qpshare.apps.bench.cases import random_problem, random_tick
from qpshare.apps.bench.timing import time_call_each

__all__ = [
    "BackendFigures",
    "bench_coordinators",
    "bench_solvers",
    "coordinators_report",
    "fastest_exact",
    "solvers_report",
]


@dataclass(frozen=True)
class BackendFigures:
    """Per-size figures of one backend; times in seconds."""

    name: str
    size: int
    median: float
    p99: float
    max_error: float
    failures: int
    ratio_to_qpsolvers_osqp: float


def bench_solvers(
    sizes: tuple[int, ...] = (1, 5, 20, 100, 361),
    n: int = 300,
    seed: int = 0,
    progress: bool = False,
) -> list[BackendFigures]:
    """Time every installed backend on the same problems; error against the exact solver.

    Args:
        sizes: Row counts.
        n: Problems per size.
        seed: Seed of the problems.
        progress: Show a progress bar (tqdm) over sizes and backends.

    Returns:
        One entry per backend and size.
    """
    from tqdm import tqdm

    from qpshare.control.solvers import available_backends, check_answer, make_backend

    exact = make_backend("exact")
    names = available_backends()
    out: list[BackendFigures] = []
    bar = tqdm(total=len(sizes) * len(names), desc="backends", disable=not progress)
    for m in sizes:
        rng = np.random.default_rng(seed + m)
        problems = [random_problem(rng, m) for _ in range(n)]
        refs = [exact.solve(G, h, r) for G, h, r in problems]
        medians: dict[str, tuple[float, float, float, int]] = {}
        for name in names:
            bar.set_postfix_str(f"{name}, {m} rows")
            bar.update()
            backend = make_backend(name)
            backend.solve(*problems[0])  # warm-up: imports, compilation, workspaces
            times, worst, failures = [], 0.0, 0
            for (G, h, r), ref in zip(problems, refs, strict=True):
                t0 = time.perf_counter()
                try:
                    res = backend.solve(G, h, r)
                except Exception:
                    times.append(time.perf_counter() - t0)
                    failures += 1
                    continue
                times.append(time.perf_counter() - t0)
                if ref.status != "optimal":
                    failures += res.status == "optimal"
                    continue
                if res.status != "optimal" or check_answer(res.u, G, h):
                    failures += 1
                    continue
                worst = max(worst, float(np.max(np.abs(res.u - ref.u))))
            medians[name] = (
                statistics.median(times),
                float(np.percentile(times, 99)),
                worst,
                failures,
            )
        base = medians.get("qpsolvers-osqp", (math.nan,))[0]
        for name, (med, p99, worst, failures) in medians.items():
            out.append(BackendFigures(name, m, med, p99, worst, failures, med / base))
    bar.close()
    return out


def solvers_report(figures: list[BackendFigures]) -> str:
    """A table of :func:`bench_solvers` for the terminal."""
    lines = [
        "QP backends, min ½‖u − r‖² s.t. G u <= h (µs per solve, Python call included)",
        f"{'backend':20s} {'rows':>5s} {'median':>9s} {'p99':>9s} {'vs qpsolvers-osqp':>18s} "
        f"{'max |u − u*|':>13s} {'failures':>8s}",
    ]
    for f in figures:
        lines.append(
            f"{f.name:20s} {f.size:5d} {f.median * 1e6:9.1f} {f.p99 * 1e6:9.1f} "
            f"{f.ratio_to_qpsolvers_osqp:17.3f}x {f.max_error:13.2e} {f.failures:8d}"
        )
    lines.append("fastest backend exact to 1e-9 with no failure, by size (median µs):")
    for size, best in fastest_exact(figures).items():
        lines.append(f"  {size:5d} rows: {best.name} ({best.median * 1e6:.1f})")
    return "\n".join(lines)


def fastest_exact(figures: list[BackendFigures], tol: float = 1e-9) -> dict[int, BackendFigures]:
    """At each size, the fastest backend (by median) whose answers were exact and never failed.

    Args:
        figures: What :func:`bench_solvers` measured.
        tol: Largest error against the exact solver that counts as exact [m/s].

    Returns:
        The winner at each size measured (a size where no backend qualified is left out).
    """
    out: dict[int, BackendFigures] = {}
    for f in figures:
        if (
            f.max_error <= tol
            and f.failures == 0
            and (f.size not in out or f.median < out[f.size].median)
        ):
            out[f.size] = f
    return dict(sorted(out.items()))


def bench_coordinators(n: int = 2000, seed: int = 1) -> dict[str, float]:
    """Median decision time of the coordinators on the same random ticks, beside bare solves.

    For each QP coordinator, the baseline is a bare ``qpsolvers.solve_qp(..., solver="daqp")``
    of the same tick's rows (those of :meth:`~qpshare.control.coordinators.QPCoordinator.build`,
    built beforehand), timed in the same run on the ticks that have rows; the ratio is the
    decision's median over those ticks to the solve's.

    Args:
        n: Number of ticks.
        seed: Seed.

    Returns:
        Median seconds per decision, by coordinator; for each QP coordinator also
        ``"NAME: qpsolvers-daqp, same rows"`` [s] and ``"NAME: decision / solve"`` (a ratio).
    """
    import qpsolvers

    from qpshare.control.coordinators import PaperCoordinator, QPCoordinator

    rng = np.random.default_rng(seed)
    ticks = [random_tick(rng) for _ in range(n)]
    out = {}
    for name, c in (
        ("paper", PaperCoordinator()),
        ("qp (exact)", QPCoordinator()),
        (
            "qp barrier + limits",
            QPCoordinator(stop_rule="none", barrier_gain=1.5, speed_limits=True),
        ),
    ):
        c.decide(ticks[0])
        times = time_call_each(c.decide, ticks)
        out[name] = statistics.median(times)
        if not isinstance(c, QPCoordinator):
            continue
        problems = [(i, c.build(t)) for i, t in enumerate(ticks)]
        solved = [
            (i, -p.u_ref, p.rows.G, p.rows.h) for i, p in problems if len(p.rows) and not p.stop
        ]
        eye = np.eye(2)
        qpsolvers.solve_qp(eye, *solved[0][1:], solver="daqp")
        base = []
        for _, q, G, h in solved:
            t0 = time.perf_counter()
            qpsolvers.solve_qp(eye, q, G, h, solver="daqp")
            base.append(time.perf_counter() - t0)
        same = statistics.median(times[s[0]] for s in solved)
        out[f"{name}: qpsolvers-daqp, same rows"] = statistics.median(base)
        out[f"{name}: decision / solve"] = same / statistics.median(base)
    return out


def coordinators_report(figures: dict[str, float]) -> str:
    """What ``qpshare bench solvers`` prints of :func:`bench_coordinators`."""
    lines = ["coordinators, median µs per decision on the same random ticks:"]
    for name, t in figures.items():
        if name.endswith("/ solve"):
            lines.append(f"  {name:44s} {t:8.2f}x (target <= 1.5x)")
        else:
            lines.append(f"  {name:44s} {t * 1e6:8.1f}")
    return "\n".join(lines)
