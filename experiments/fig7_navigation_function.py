"""Fig. 7 of the paper: the navigation function to a goal, on the built-in room and a real map.

Usage: ``python experiments/fig7_navigation_function.py [--quick] [--out-dir DIR]``
"""

from __future__ import annotations

import sys
from pathlib import Path

from _common import maps_dir, parser, report

from qpshare import NavigationFunction, load_map
from qpshare.apps.plotting import navigation_figure, save_figure
from qpshare.planning.builtin_maps import builtin_map

REAL_MAP = ("willow_full_navtut", "willow-full.yaml", (41.15, 20.95))


def main(argv: list[str] | None = None) -> list[Path]:
    args = parser(__doc__ or "").parse_args(argv)
    written = []
    room = NavigationFunction(builtin_map("paper_room"), (8.5, 3.2), robot_radius=0.35)
    written.append(
        save_figure(
            navigation_figure(room, "Fig. 7: navigation function, paper_room"),
            args.out_dir / "fig7_paper_room.png",
        )
    )
    folder, name, goal = REAL_MAP
    path = maps_dir() / folder / name
    if path.is_file():
        nav = NavigationFunction(load_map(path), goal, robot_radius=0.35)
        title = f"Fig. 7 on a real map: {folder}"
        written.append(
            save_figure(navigation_figure(nav, title), args.out_dir / f"fig7_{folder}.png")
        )
    else:
        print(f"skipped the real map: {path} not found", file=sys.stderr)
    return report(written)


if __name__ == "__main__":
    main()
