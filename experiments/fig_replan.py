"""Fig. 8-like runs of the mapping layer: a blocked plan replanned, and a tight door under noise.

(a) A wall with two doors; an unmodelled disc sits in the upper door, on the plan.  ``qp-nomap``
follows the nominal plan into it and stalls.  (b) ``qp`` on the mapping layer sees it, replans
through the lower door and reaches the goal; the layer's occupied cells and the replanned path
are drawn.  (c) A door 10 cm wider than the chair, 2 cm range noise, ``qp``.

Writes ``experiments/figures/replan.png``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import parser, report

from qpshare.apps.plotting import draw_map, draw_obstacles, draw_path_by_mode, save_figure
from qpshare.planning.grid import OccupancyGrid
from qpshare.sim.scenarios import Scenario
from qpshare.sim.simulator import Simulator
from qpshare.sim.world import Circle, World


def two_doors() -> OccupancyGrid:
    """8 x 4 m, a wall at x = 4 m with doors at y = 0.4..1.4 m and y = 2.6..3.6 m."""
    occ = np.zeros((80, 160), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[:, 80] = True
    occ[8:28, 80] = False
    occ[52:72, 80] = False
    return OccupancyGrid(occ, resolution=0.05)


def tight_door() -> OccupancyGrid:
    """6 x 6 m, a wall at x = 3 m with a 0.8 m door."""
    occ = np.zeros((120, 120), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[:, 60] = True
    occ[52:68, 60] = False
    return OccupancyGrid(occ, resolution=0.05)


def simulate(
    grid: OccupancyGrid,
    world: World,
    name: str,
    start: tuple[float, float, float],
    goal: tuple[float, float],
    noise: float,
) -> Simulator:
    """A simulator of the run (with a Replanner for the map variants)."""
    scenario = Scenario.autonomous(
        grid, start, goal, name, obstacles=world.obstacles, noise=noise, duration=60.0
    )
    return scenario.simulator()


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    fig, axes = plt.subplots(1, 3, figsize=(16.0, 4.8), gridspec_kw={"width_ratios": [2, 2, 1.3]})
    grid = two_doors()
    world = World(grid, [Circle((4.0, 3.1), 0.45)])
    start, goal = (1.0, 3.1, 0.0), (7.0, 3.1)
    for ax, name in zip(axes[:2], ("qp-nomap", "qp"), strict=True):
        sim = simulate(grid, world, name, start, goal, 0.01)
        ep = sim.run(0)
        draw_map(ax, grid)
        draw_obstacles(ax, world)
        q = np.stack([ep.log["qx"], ep.log["qy"]], axis=1)
        nominal = sim.nav.descend(q[0]) if sim.nav is not None else q[:1]
        ax.plot(*nominal.T, "--", color="tab:blue", lw=1.2, label="nominal plan")
        if sim.planner is not None:
            layer = np.argwhere(sim.planner.costmap.occupied())
            pts = grid.cell_to_world(layer)
            ax.plot(*pts.T, "s", ms=2.5, color="tab:orange", label="layer: occupied cells")
            last = sim.planner.nav
            if last is not None:
                ax.plot(*last.descend(q[0]).T, ":", color="tab:purple", lw=1.5, label="replanned")
        draw_path_by_mode(ax, q, ep.modes())
        ax.plot(*goal, "*", color="tab:red", ms=14, linestyle="none", label="goal")
        replans = "" if sim.planner is None else f", {sim.planner.replans} replans"
        ax.set_title(f"({'ab'[name == 'qp']}) {name}: {ep.metrics['reason']}{replans}")
        ax.legend(loc="lower left", fontsize=7, framealpha=0.9)
    door = tight_door()
    ax = axes[2]
    sim = simulate(door, World(door, []), "qp", (1.2, 3.1, 0.0), (5.0, 3.0), 0.02)
    ep = sim.run(0)
    draw_map(ax, door)
    q = np.stack([ep.log["qx"], ep.log["qy"]], axis=1)
    draw_path_by_mode(ax, q, ep.modes())
    ax.set_xlim(1.0, 5.2)
    ax.set_ylim(1.6, 4.4)
    ax.set_title(
        f"(c) 0.8 m door, 2 cm noise, qp: {ep.metrics['reason']},\n"
        f"min clearance {ep.metrics['min_clearance'] * 100:.1f} cm"
    )
    ax.legend(loc="lower left", fontsize=7)
    fig.tight_layout()
    report([save_figure(fig, args.out_dir / "replan.png")])


if __name__ == "__main__":
    main()
