"""Before/after the mapping layer: random start/goal pairs on every shared map.

For each shared map, start/goal pairs drawn at random among the cells where the chair's disc plus
the margin fits and that the planner accepts (the goal reachable from the start on the static
map), 3 to 15 m apart.  Each pair is run with no unmodelled obstacle and with two circles near the
plan (radius 0.3 m, on the nominal path at 35% and 65% of its length, offset sideways by up to
0.3 m), by the autonomous user with ``stall_time`` 10 s, 1 cm range noise and a time limit of three
times the plan's length at full speed (at least 120 s), under four
coordinators: ``qp-nomap`` and ``paper`` (the nominal plan and the memory of returns, as before
this change) and ``qp`` and ``paper+map`` (the mapping layer and replanning).  ``solvable`` says
whether the goal is reachable by the disc in the true world (circles rasterised into the grid).

Writes ``experiments/results/planner_sweep.csv`` (one row per episode),
``experiments/results/planner_sweep.md`` (the table) and ``planner_sweep.png`` (the outcomes) in
the figures folder; ``--quick`` runs one pair on one map and writes all three to the figures
folder.
"""

from __future__ import annotations

import csv
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import ROOT, maps_dir, parser, report

from qpshare.control.chair import ChairParams, ChairState
from qpshare.errors import GoalError
from qpshare.planning.costmap import Costmap
from qpshare.planning.grid import OccupancyGrid
from qpshare.planning.mapfile import load_map
from qpshare.planning.navigation import DEFAULT_MARGIN, NavigationFunction
from qpshare.planning.replan import Replanner
from qpshare.sim.scenarios.parts import COORDINATORS, make_coordinator
from qpshare.sim.sensors import IRSensors, Laser
from qpshare.sim.simulator import Simulator
from qpshare.sim.world import Circle, World

VARIANTS = ("qp-nomap", "paper", "qp", "paper+map")
RESULTS = ROOT / "experiments" / "results"


def _pairs(
    grid: OccupancyGrid, n: int, rng: np.random.Generator, chair: ChairParams
) -> list[tuple[tuple[float, float, float], tuple[float, float], NavigationFunction]]:
    free = np.argwhere(grid.distance_to_boxes() > chair.radius + DEFAULT_MARGIN + 0.05)
    out: list[tuple[tuple[float, float, float], tuple[float, float], NavigationFunction]] = []
    tries = 0
    while len(out) < n and tries < 200 * n:
        tries += 1
        a, b = grid.cell_to_world(free[rng.integers(len(free), size=2)])
        if not 3.0 <= float(np.hypot(*(a - b))) <= 15.0:
            continue
        heading = float(rng.uniform(-np.pi, np.pi))
        start = (
            float(a[0]) - chair.d * np.cos(heading),
            float(a[1]) - chair.d * np.sin(heading),
            heading,
        )
        q0 = ChairState(*start).q(chair.d)
        try:
            nav = NavigationFunction(
                grid, b, robot_radius=chair.radius, margin=DEFAULT_MARGIN, start=q0
            )
        except GoalError:
            continue
        out.append((start, (float(b[0]), float(b[1])), nav))
    return out


def _circles(nav: NavigationFunction, q0: np.ndarray, rng: np.random.Generator) -> list[Circle]:
    path = nav.descend(q0, max_steps=400_000)
    length = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])
    out = []
    for frac in (0.35, 0.65):
        k = int(np.searchsorted(length, frac * length[-1]))
        k = min(max(k, 1), len(path) - 2)
        tangent = path[k + 1] - path[k - 1]
        normal = np.array([-tangent[1], tangent[0]]) / (np.hypot(*tangent) + 1e-12)
        centre = path[k] + normal * rng.uniform(-0.3, 0.3)
        out.append(Circle((float(centre[0]), float(centre[1])), 0.3))
    return out


def _solvable(
    grid: OccupancyGrid, circles: list[Circle], q0: np.ndarray, goal: tuple[float, float]
) -> bool:
    cells = np.argwhere(np.ones(grid.shape, dtype=bool))
    centres = grid.cell_to_world(cells)
    occ = grid.occupied.copy()
    for c in circles:
        # a cell is blocked when its square meets the circle
        near = np.clip(
            np.asarray(c.center), centres - grid.resolution / 2, centres + grid.resolution / 2
        )
        hit = np.hypot(*(near - np.asarray(c.center)).T) <= c.radius
        occ.reshape(-1)[hit] = True
    true = OccupancyGrid(
        occ, resolution=grid.resolution, origin=grid.origin, unknown=grid.unknown & ~occ
    )
    try:
        NavigationFunction(true, goal, robot_radius=0.35, start=q0)
    except GoalError:
        return False
    return True


def run_episode(
    grid: OccupancyGrid,
    nav: NavigationFunction,
    start: tuple[float, float, float],
    circles: list[Circle],
    variant: str,
    seed: int,
) -> dict[str, object]:
    chair = ChairParams()
    spec = COORDINATORS[variant]
    planner = None
    if spec.get("map"):
        planner = Replanner(
            grid,
            nav.goal,
            robot_radius=chair.radius,
            costmap=Costmap(grid, noise_std=0.01),
            nav=nav,
        )
    sim = Simulator(
        World(grid, circles),
        make_coordinator(spec, chair),
        start,
        nav,
        laser=Laser(noise_std=0.01),
        ir=IRSensors(noise_std=0.01),
        duration=max(120.0, 3.0 * float(nav.value(ChairState(*start).q(chair.d))) / chair.v_max),
        stall_time=10.0,
        planner=planner,
    )
    t0 = time.perf_counter()
    ep = sim.run(seed)
    m = ep.metrics
    return {
        "reason": m["reason"],
        "time": round(float(m["time"]), 2),
        "collisions": m["collisions"],
        "min_clearance": round(float(m["min_clearance"]), 4),
        "replans": 0 if planner is None else planner.replans,
        "replan_ms_max": 0.0
        if planner is None or not planner.replan_times
        else round(1e3 * max(planner.replan_times), 1),
        "no_path_ticks": int(sum(1 for x in ep.modes() if x == "no_path")),
        "wall_s": round(time.perf_counter() - t0, 2),
    }


def main() -> None:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--pairs", type=int, default=5, help="start/goal pairs per map")
    p.add_argument("--budget", type=float, default=480.0, help="wall-clock budget [s]")
    args = p.parse_args()
    pairs = 1 if args.quick else args.pairs
    rng = np.random.default_rng(12)
    chair = ChairParams()
    rows: list[dict[str, object]] = []
    t_start = time.perf_counter()
    maps = sorted(maps_dir().glob("*/*.yaml"))[: 1 if args.quick else None]
    work = []
    for path in maps:
        grid = load_map(path)
        for i, (start, goal, nav) in enumerate(_pairs(grid, pairs, rng, chair)):
            work.append((path.parent.name, grid, i, start, goal, nav))
    # interleave maps and pairs so a budget cut keeps every map in the table
    work.sort(key=lambda w: (w[2], w[0]))
    for name, grid, i, start, goal, nav in work:
        if time.perf_counter() - t_start > args.budget:
            break
        q0 = ChairState(*start).q(chair.d)
        for obstacles in ("none", "two circles"):
            circles = [] if obstacles == "none" else _circles(nav, q0, rng)
            solvable = _solvable(grid, circles, q0, goal)
            for variant in VARIANTS:
                row = {
                    "map": name,
                    "pair": i,
                    "obstacles": obstacles,
                    "variant": variant,
                    "solvable": solvable,
                }
                row.update(run_episode(grid, nav, start, circles, variant, seed=1000 + i))
                rows.append(row)
                print(row, flush=True)
    folder = args.out_dir if args.quick else RESULTS
    folder.mkdir(parents=True, exist_ok=True)
    out = folder / "planner_sweep.csv"
    with out.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    lines = [
        "| obstacles | variant | episodes | solvable | goal | collided | stalled | timeout |"
        " goal on solvable |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for obstacles in ("none", "two circles"):
        for variant in VARIANTS:
            sel = [r for r in rows if r["obstacles"] == obstacles and r["variant"] == variant]
            if not sel:
                continue
            solv = [r for r in sel if r["solvable"]]

            def count(rs: list[dict[str, object]], reason: str) -> int:
                return sum(1 for r in rs if r["reason"] == reason)

            lines.append(
                f"| {obstacles} | {variant} | {len(sel)} | {len(solv)} | {count(sel, 'goal')} | "
                f"{count(sel, 'collision')} | {count(sel, 'stalled')} | {count(sel, 'timeout')} | "
                f"{count(solv, 'goal')} / {len(solv)} |"
            )
    n_pairs = len({(r["map"], r["pair"]) for r in rows})
    head = (
        f"Planner sweep: {n_pairs} start/goal pairs over {len({r['map'] for r in rows})} shared "
        f"maps, autonomous user, stall_time 10 s, 1 cm range noise, "
        f"{time.perf_counter() - t_start:.0f} s wall clock.\n\n"
    )
    md = out.with_suffix(".md")
    md.write_text(head + "\n".join(lines) + "\n")
    print(head + "\n".join(lines))
    png = outcome_figure(rows, args.out_dir / "planner_sweep.png")
    report([out, md, png])


def outcome_figure(rows: list[dict[str, object]], path: Path) -> Path:
    """Stacked bars of the outcomes per obstacle setting and variant."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from qpshare.apps.plotting import save_figure

    reasons = (("goal", "tab:green"), ("stalled", "tab:orange"), ("collision", "tab:red"))
    fig, ax = plt.subplots(figsize=(9.0, 4.2))
    labels = []
    for i, (obstacles, variant) in enumerate(
        (o, v) for o in ("none", "two circles") for v in VARIANTS
    ):
        sel = [r for r in rows if r["obstacles"] == obstacles and r["variant"] == variant]
        labels.append(f"{variant}\n{obstacles}")
        bottom = 0.0
        for reason, colour in (*reasons, ("timeout", "0.6")):
            share = sum(1 for r in sel if r["reason"] == reason) / max(len(sel), 1)
            ax.bar(i, share, bottom=bottom, color=colour, label=reason if i == 0 else None)
            bottom += share
    ax.set_xticks(range(len(labels)), labels, fontsize=7)
    ax.set_ylabel("share of episodes")
    ax.set_title("Shared maps, random start/goal pairs: outcome by coordinator")
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    return save_figure(fig, path)


if __name__ == "__main__":
    main()
