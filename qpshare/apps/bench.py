"""Benchmarks, each reported as a ratio to a baseline measured in the same run.

The machine this runs on is shared and noisy, so absolute times are medians over repeats and
every figure that matters is also given relative to a reference implementation timed alongside.
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import csgraph

from qpshare.control.chair import ChairParams
from qpshare.control.tick import Tick
from qpshare.planning.grid import OccupancyGrid
from qpshare.planning.navigation import NavigationFunction
from qpshare.reference import grid_graph

__all__ = [
    "BackendFigures",
    "NavfnBenchmark",
    "bench_behaviours",
    "bench_coordinators",
    "bench_navfn",
    "bench_scan",
    "bench_solvers",
    "bench_tick",
    "random_problem",
    "random_rect_grid",
    "random_tick",
    "solvers_report",
    "time_call",
    "time_call_each",
]


def time_call(fn: Callable[[], object], repeats: int) -> list[float]:
    """Wall-clock times of repeated calls [s].

    Args:
        fn: The call to time.
        repeats: Number of calls.

    Returns:
        One time per call.
    """
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def random_rect_grid(
    size: int, rng: np.random.Generator, n_rects: int | None = None, resolution: float = 0.05
) -> OccupancyGrid:
    """A square grid with random axis-aligned rectangular obstacles and a wall around it.

    Args:
        size: Cells per side.
        rng: Random generator.
        n_rects: Number of rectangles; about one per 13,000 cells by default.
        resolution: Cell size [m].

    Returns:
        The grid.
    """
    occ = np.zeros((size, size), dtype=bool)
    count = max(1, size * size // 13_000) if n_rects is None else n_rects
    for _ in range(count):
        r, c = rng.integers(0, size, 2)
        h, w = rng.integers(max(1, size // 400), max(2, size // 25), 2)
        occ[r : r + h, c : c + w] = True
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    return OccupancyGrid(occ, resolution=resolution)


@dataclass(frozen=True)
class NavfnBenchmark:
    """Result of :func:`bench_navfn`; times in seconds."""

    size: int
    robot_radius: float
    qpshare_times: list[float]
    scipy_times: list[float]

    @property
    def qpshare_median(self) -> float:
        """Median build time of :class:`NavigationFunction` [s]."""
        return statistics.median(self.qpshare_times)

    @property
    def scipy_median(self) -> float:
        """Median time of building the csgraph graph and running its Dijkstra [s]."""
        return statistics.median(self.scipy_times)

    @property
    def ratio(self) -> float:
        """How many times faster qpshare is than the scipy baseline."""
        return self.scipy_median / self.qpshare_median

    def report(self) -> str:
        """A few lines for the terminal."""
        return (
            f"navigation function on a {self.size} x {self.size} grid, radius "
            f"{self.robot_radius} m\n"
            f"  qpshare NavigationFunction : median {self.qpshare_median:.3f} s "
            f"over {len(self.qpshare_times)} builds (target <= 1 s)\n"
            f"  scipy csgraph 8-connected  : median {self.scipy_median:.3f} s "
            f"over {len(self.scipy_times)} builds (graph + Dijkstra)\n"
            f"  ratio scipy / qpshare      : {self.ratio:.1f}x (target >= 4x)"
        )


def bench_navfn(
    size: int = 2000, repeats: int = 5, baseline_repeats: int = 3, seed: int = 0
) -> NavfnBenchmark:
    """Time the navigation function against scipy's csgraph Dijkstra on the same grid.

    Both compute shortest paths on the 8-connected grid grown by the robot radius; qpshare also
    inflates the grid and extends φ into the obstacles within its time.

    Args:
        size: Cells per side.
        repeats: Timed builds of the navigation function (after one untimed warm-up build).
        baseline_repeats: Timed runs of the scipy baseline.
        seed: Seed of the random grid and goal.

    Returns:
        The measured times.
    """
    rng = np.random.default_rng(seed)
    grid = random_rect_grid(size, rng)
    radius = 0.35
    grown = grid.inflate(radius)
    free = np.argwhere(grown.free)
    goal_cell = free[rng.integers(len(free))]
    goal = grid.cell_to_world(goal_cell)

    def ours() -> None:
        NavigationFunction(grid, goal, robot_radius=radius)

    blocked: NDArray[np.bool_] = grown.blocked()

    def theirs() -> None:
        graph = grid_graph(blocked)
        csgraph.dijkstra(graph, directed=False, indices=int(goal_cell[0] * size + goal_cell[1]))

    ours()
    return NavfnBenchmark(
        size, radius, time_call(ours, repeats), time_call(theirs, baseline_repeats)
    )


def random_tick(
    rng: np.random.Generator,
    *,
    goal: bool | None = None,
    user: bool | None = None,
    n_obstacles: int | None = None,
    chair: ChairParams | None = None,
    delta: float = 0.5,
) -> Tick:
    """A random but plausible tick: a chair, maybe a goal, maybe a user, returns around it.

    Returns lie between just outside the chair's disc and a little beyond the activation
    distance, in clusters like the laser's.

    Args:
        rng: Random generator.
        goal: Whether there is a goal (random when None).
        user: Whether the user pushes the stick (random when None).
        n_obstacles: Number of returns (random 0..40 when None).
        chair: The chair (its radius and v_max).
        delta: Activation distance the returns are placed around [m].

    Returns:
        The tick.
    """
    p = chair or ChairParams()
    q = rng.uniform(-5.0, 5.0, 2)
    theta = float(rng.uniform(-math.pi, math.pi))
    has_goal = bool(rng.random() < 0.7) if goal is None else goal
    has_user = bool(rng.random() < 0.6) if user is None else user
    grad = None
    if has_goal:
        a = rng.uniform(-math.pi, math.pi)
        grad = p.v_max * rng.uniform(0.2, 1.0) * np.array([math.cos(a), math.sin(a)])
    u_h = p.v_max * rng.uniform(-1.0, 1.0, 2) if has_user else None
    k = int(rng.integers(0, 41)) if n_obstacles is None else n_obstacles
    centre = rng.uniform(-math.pi, math.pi)
    spread = rng.uniform(0.05, 2.0)
    bearings = centre + spread * rng.standard_normal(k)
    ranges = p.radius + rng.uniform(0.005, delta + 0.3, k)
    pts = q + ranges[:, None] * np.stack([np.cos(bearings), np.sin(bearings)], axis=1)
    nu = np.array([rng.uniform(-p.v_max, p.v_max), rng.uniform(-p.omega_max, p.omega_max)])
    return Tick(q, theta, u_h, grad, pts, nu)


def random_problem(
    rng: np.random.Generator, m: int
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """A projection QP like a tick's.

    It has m unit rows toward clustered returns and a reference velocity that violates some.

    Half the problems have the paper's rows (h = 0), half barrier rows (h = α (c − c_min) with
    clearances between 0 and 0.5 m).

    Args:
        rng: Random generator.
        m: Number of rows.

    Returns:
        (G, h, r).
    """
    centre = rng.uniform(-math.pi, math.pi)
    bearings = centre + rng.uniform(0.1, 1.5) * rng.standard_normal(m)
    G = np.stack([np.cos(bearings), np.sin(bearings)], axis=1)
    h = np.zeros(m) if rng.random() < 0.5 else 1.5 * (rng.uniform(0.0, 0.5, m) - 0.1)
    a = centre + rng.uniform(-1.2, 1.2)
    r = rng.uniform(0.2, 1.1) * np.array([math.cos(a), math.sin(a)])
    return G, h, r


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
    sizes: tuple[int, ...] = (1, 5, 20, 100, 361), n: int = 300, seed: int = 0
) -> list[BackendFigures]:
    """Time every installed backend on the same problems; error against the exact solver.

    Args:
        sizes: Row counts.
        n: Problems per size.
        seed: Seed of the problems.

    Returns:
        One entry per backend and size.
    """
    from qpshare.control.solvers import available_backends, check_answer, make_backend

    exact = make_backend("exact")
    names = available_backends()
    out: list[BackendFigures] = []
    for m in sizes:
        rng = np.random.default_rng(seed + m)
        problems = [random_problem(rng, m) for _ in range(n)]
        refs = [exact.solve(G, h, r) for G, h, r in problems]
        medians: dict[str, tuple[float, float, float, int]] = {}
        for name in names:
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
    exact = [f for f in figures if f.max_error <= 1e-9 and f.failures == 0]
    by_name: dict[str, float] = {}
    for f in exact:
        by_name[f.name] = by_name.get(f.name, 0.0) + f.median
    sizes = {f.size for f in figures}
    complete = {k: v for k, v in by_name.items() if sum(g.name == k for g in exact) == len(sizes)}
    if complete:
        best = min(complete, key=complete.__getitem__)
        lines.append(f"fastest backend exact to 1e-9 at every size: {best}")
    return "\n".join(lines)


def bench_coordinators(n: int = 2000, seed: int = 1) -> dict[str, float]:
    """Median decision time of the paper's heuristic and of the QP on the same random ticks.

    Args:
        n: Number of ticks.
        seed: Seed.

    Returns:
        Median seconds per decision, by coordinator.
    """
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
        out[name] = statistics.median(time_call_each(c.decide, ticks))
    return out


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


def time_call_each(fn: Callable[[Tick], object], items: list[Tick]) -> list[float]:
    """Wall-clock time of one call per item [s]."""
    out = []
    for item in items:
        t0 = time.perf_counter()
        fn(item)
        out.append(time.perf_counter() - t0)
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
    from qpshare.control.tick import build_tick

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


def bench_scan(repeats: int = 1500, baseline_repeats: int = 20, seed: int = 0) -> dict[str, float]:
    """Time one 361-beam laser scan against the exact numpy traversal of the reference.

    The world: a 1000 x 1000 grid at 5 cm with random boxes, 8 m range, 10 moving circles and 10
    boxes (40 segments) unknown to the map; the baseline is :mod:`qpshare.reference`.

    Args:
        repeats: Timed scans (each from another random free pose).
        baseline_repeats: Timed numpy scans.
        seed: Seed of the world and the poses.

    Returns:
        Median seconds per scan of ``qpshare`` and ``numpy``, and their ``ratio``.
    """
    from qpshare.reference import numpy_grid_traversal, rays_vs_circles, rays_vs_segments
    from qpshare.sim.sensors import Laser
    from qpshare.sim.world import Circle, ConstantVelocity, Polygon, World

    rng = np.random.default_rng(seed)
    grid = random_rect_grid(1000, rng)
    free = grid.cell_to_world(np.argwhere(grid.inflate(0.5).free))
    obstacles: list[Circle | Polygon] = []
    for _ in range(10):
        c = free[rng.integers(len(free))]
        obstacles.append(
            Circle(
                (float(c[0]), float(c[1])),
                float(rng.uniform(0.2, 0.4)),
                ConstantVelocity(*rng.uniform(-1.0, 1.0, 2)),
            )
        )
    for _ in range(10):
        c = free[rng.integers(len(free))]
        w, h = rng.uniform(0.3, 1.0, 2)
        obstacles.append(
            Polygon(((c[0], c[1]), (c[0] + w, c[1]), (c[0] + w, c[1] + h), (c[0], c[1] + h)))
        )
    world = World(grid, obstacles)
    laser = Laser(noise_std=0.0, offset=0.0)
    poses = [
        (*free[rng.integers(len(free))], float(rng.uniform(-math.pi, math.pi))) for _ in range(64)
    ]
    laser.scan(world, poses[0], 0.0)
    ours = []
    for k in range(repeats):
        pose = poses[k % len(poses)]
        t = 0.01 * k
        t0 = time.perf_counter()
        laser.scan(world, pose, t)
        ours.append(time.perf_counter() - t0)
    res = grid.resolution
    theirs = []
    for k in range(baseline_repeats):
        x, y, th = poses[k % len(poses)]
        t = 0.01 * k
        t0 = time.perf_counter()
        snap = world.snapshot(t)
        g = grid.world_to_grid(np.array([x, y]))
        ang = th - grid.origin[2] + laser.angles
        r = numpy_grid_traversal(grid.occupied, float(g[0]), float(g[1]), ang, 8.0 / res) * res
        r = np.minimum(r, rays_vs_circles(x, y, laser.angles + th, snap.circles))
        r = np.minimum(r, rays_vs_segments(x, y, laser.angles + th, snap.segments))
        theirs.append(time.perf_counter() - t0)
    a, b = statistics.median(ours), statistics.median(theirs)
    return {"qpshare": a, "numpy": b, "ratio": b / a}
