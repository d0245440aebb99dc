"""Fig. 8 of the paper, for the paper's heuristic and the QP.

Left: the autonomous run past an unmodelled obstacle; right: the semi-autonomous run in which
the user joins in.

Usage: ``python experiments/fig8_trajectories.py [--quick] [--out-dir DIR]``
"""

from __future__ import annotations

from pathlib import Path

from _common import parser, report

from qpshare.apps.plotting import save_figure, trajectory_figure
from qpshare.sim.scenarios import COORDINATORS, load_scenario

PANELS = (("paper_room", "fig8_left"), ("paper_room_user", "fig8_right"))


def main(argv: list[str] | None = None) -> list[Path]:
    args = parser(__doc__ or "").parse_args(argv)
    written = []
    for scenario_name, stem in PANELS:
        for coordinator in ("paper", "qp"):
            scenario = load_scenario(scenario_name).with_coordinator(COORDINATORS[coordinator])
            if args.quick:
                scenario.duration = 5.0
            sim = scenario.simulator()
            episode = sim.run(scenario.seed)
            m = episode.metrics
            title = (
                f"{scenario_name}, {coordinator}: {m['reason']} after {m['time']:.1f} s, "
                f"min clearance {m['min_clearance']:.2f} m"
            )
            fig = trajectory_figure(
                sim.world, episode, goal=scenario.goal, plan=scenario.planned_path(), title=title
            )
            written.append(save_figure(fig, args.out_dir / f"{stem}_{coordinator}.png"))
    return report(written)


if __name__ == "__main__":
    main()
