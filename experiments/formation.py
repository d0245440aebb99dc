"""Formation-style behaviours in closed loop: following a companion, two chairs in formation.

1. A chair follows a walking caregiver while its user drives (a :class:`DistanceBand`
   [0.9, 2.0] m), through the built-in room and along a corridor of the real Willow Garage
   map, with and without the band; a person crosses the room and one walks the other way in
   the corridor, so at times the band has to give way to the obstacle rows.
2. Two chairs in formation down the corridor and through the 0.9 m doorway of
   ``corridor_doorway``: the follower's slot is 1.1 m behind and 0.45 m to the right of the
   leader, which keeps to the middle of the corridor; with and without the behaviours.

Every configuration runs on the same seeds.  Written: one figure per configuration (paths and
the band over time, for the first seed) and ``results/formation_summary.md`` with the figures
over all seeds.

Usage: ``python experiments/formation.py [--quick] [--seeds N] [--out-dir DIR]``
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from _common import ROOT, maps_dir, parser, report

from qpshare.apps.plotting import group_scenario_figure, save_figure
from qpshare.sim.fleet import FleetEpisode
from qpshare.sim.groups import GROUP_SCENARIOS, band_summary

CONFIGS = (
    ("follow_paper_room", "follow paper_room, band"),
    ("follow_willow", "follow willow, band"),
    ("doorway_formation", "doorway, behaviours"),
)


def _row(
    name: str, runs: list[FleetEpisode], values: list[np.ndarray], band: tuple[float, float]
) -> str:
    chairs = list(runs[0].episodes)
    reached = np.mean([all(r.episodes[c].metrics["reached"] for c in chairs) for r in runs])
    collisions = sum(r.episodes[c].metrics["collisions"] for r in runs for c in chairs)
    time = np.median([max(r.episodes[c].metrics["time"] for c in chairs) for r in runs])
    summaries = [band_summary(v, *band) for v in values]
    inside = np.nanmedian([s["inside"] for s in summaries])
    worst = np.nanmax([s["max"] for s in summaries])
    gave_way = np.median([sum(r.episodes[c].metrics["slack_ticks"] for c in chairs) for r in runs])
    clearance = min(r.episodes[c].metrics["min_clearance"] for r in runs for c in chairs)
    return (
        f"| {name} | {len(runs)} | {100 * reached:.0f}% | {collisions} | {time:.1f} | "
        f"{100 * inside:.1f}% | {worst:.2f} | {gave_way * 0.05:.2f} | {clearance:.3f} |"
    )


def main(argv: list[str] | None = None) -> list[Path]:
    p = parser(__doc__ or "")
    p.add_argument("--seeds", type=int, default=20, help="seeds per configuration")
    p.add_argument(
        "--summary", type=Path, default=ROOT / "experiments" / "results" / "formation_summary.md"
    )
    args = p.parse_args(argv)
    seeds = range(1 if args.quick else args.seeds)
    have_willow = (maps_dir() / "willow_full_navtut").is_dir()
    configs = [
        (f"{key}_{'on' if on else 'off'}", f"{title} {'on' if on else 'off'}", key, on)
        for key, title in CONFIGS
        if have_willow or key != "follow_willow"
        for on in (True, False)
    ]
    written = []
    lines = [
        "# Formation-style behaviours in closed loop",
        "",
        f"`python experiments/formation.py --seeds {len(seeds)}`; seeds 0–{len(seeds) - 1}, the "
        "same for every configuration.  *Band held*: median over seeds of the fraction of ticks, "
        "after the band was first reached, within it ± 5 cm; *worst*: the largest value after "
        "first reaching it; *gave way*: median time in which a behaviour's slack was positive; "
        "*min clearance*: the smallest gap between a chair and any obstacle over all runs.",
        "",
        "| configuration | runs | all reached | collisions | median time [s] | band held | "
        "worst [m] | gave way [s] | min clearance [m] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for stem, name, key, on in configs:
        scene = GROUP_SCENARIOS[key]
        runs, values = [], []
        for seed in seeds:
            fleet = scene.build(on)
            run = fleet.run(seed)
            runs.append(run)
            values.append(scene.measure(run))
            if seed == seeds[0]:
                fig = group_scenario_figure(scene, fleet, run, values[-1], f"{name} (seed {seed})")
                written.append(save_figure(fig, args.out_dir / f"{stem}.png"))
        lines.append(_row(name, runs, values, scene.band))
    if not args.quick:
        args.summary.parent.mkdir(parents=True, exist_ok=True)
        args.summary.write_text("\n".join(lines) + "\n")
        written.append(args.summary)
    print("\n".join(lines))
    return report(written)


if __name__ == "__main__":
    main()
