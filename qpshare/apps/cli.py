"""The ``qpshare`` command line: ``navfn``, ``bench`` (and more as the library grows).

Errors of qpshare (:class:`~qpshare.errors.QPShareError`) and bad arguments end in a one-line
message on standard error and exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from qpshare.errors import QPShareError
from qpshare.planning.builtin_maps import BUILTIN_MAPS, builtin_map
from qpshare.planning.grid import OccupancyGrid, load_map

__all__ = ["main"]

DEFAULT_NAVFN_GOAL = (8.5, 3.2)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def _load_grid(map_arg: str | None) -> tuple[OccupancyGrid, str]:
    if map_arg is None:
        return builtin_map("paper_room"), "paper_room"
    if map_arg in BUILTIN_MAPS:
        return builtin_map(map_arg), map_arg
    return load_map(map_arg), Path(map_arg).stem


def _cmd_navfn(args: argparse.Namespace) -> int:
    from qpshare.apps.mapinfo import navfn_target
    from qpshare.apps.plotting import navigation_figure, save_figure
    from qpshare.planning.navigation import NavigationFunction

    grid, name, goal = navfn_target(args.map, None if args.goal is None else tuple(args.goal))
    nav = NavigationFunction(
        grid,
        goal,
        robot_radius=args.radius,
        clearance_weight=args.clearance_weight,
        start=None if args.start is None else tuple(args.start),
    )
    out = Path(args.out) if args.out else Path(f"navfn_{name}.png")
    save_figure(navigation_figure(nav), out)
    print(
        f"wrote {out}  (phi max {nav.max_reachable_value:.2f} m, "
        f"{int(nav.reachable.sum())} reachable cells)"
    )
    return 0


def _cmd_map_info(args: argparse.Namespace) -> int:
    from qpshare.apps.mapinfo import map_info

    print(map_info(_load_grid(args.map)[0], args.radius, args.goals).report())
    return 0


def _cmd_drive(args: argparse.Namespace) -> int:
    from qpshare.apps.drive.cli import run_drive_command

    return run_drive_command(args)


def _cmd_run(args: argparse.Namespace) -> int:
    from qpshare.apps.plotting import save_figure, trajectory_figure
    from qpshare.sim.scenarios import COORDINATORS, load_scenario

    scenario = load_scenario(args.scenario)
    label = "scenario"
    if args.coordinator is not None:
        if args.coordinator not in COORDINATORS:
            raise QPShareError(
                f"unknown coordinator '{args.coordinator}'; choose one of {sorted(COORDINATORS)}"
            )
        spec = dict(COORDINATORS[args.coordinator])
        label = args.coordinator
    else:
        spec = dict(scenario.coordinator_spec)
        label = next((k for k, v in COORDINATORS.items() if v == spec), "scenario")
    if args.backend is not None:
        if spec.get("type") != "qp":
            raise QPShareError("--backend applies to a QP coordinator only")
        spec["backend"] = args.backend
    scenario = scenario.with_coordinator(spec)
    seed = scenario.seed if args.seed is None else args.seed
    out = Path(args.out or f"runs/{scenario.name}-{label}-seed{seed}")
    sim = scenario.simulator()
    episode = sim.run(seed)
    plan = scenario.simulator(plan_only=True).run(seed)
    out.mkdir(parents=True, exist_ok=True)
    episode.to_csv(out / "trajectory.csv")
    episode.to_json(out / "summary.json")
    fig = trajectory_figure(
        sim.world,
        episode,
        goal=scenario.goal,
        plan=plan,
        title=f"{scenario.name}, {label}: {episode.metrics['reason']}",
    )
    save_figure(fig, out / "trajectory.png")
    if args.animate:
        from qpshare.apps.plotting import animate_run

        written = animate_run(scenario.simulator(), args.animate, seed=seed, goal=scenario.goal)
        print(f"wrote {written}")
    m = episode.metrics
    print(
        f"{scenario.name} ({label}, seed {seed}): {m['reason']} after {m['time']:.2f} s, "
        f"path {m['path_length']:.2f} m, min clearance {m['min_clearance']:.3f} m, "
        f"{m['collisions']} collisions"
    )
    print(f"wrote {out}/trajectory.csv, summary.json, trajectory.png")
    return 0


def _cmd_group(args: argparse.Namespace) -> int:
    import json

    from qpshare.apps.plotting import group_scenario_figure, save_figure
    from qpshare.sim.groups import GROUP_SCENARIOS, band_summary

    scene = GROUP_SCENARIOS[args.scenario]
    on = not args.no_behaviours
    fleet = scene.build(on)
    run = fleet.run(args.seed)
    values = scene.measure(run)
    held = band_summary(values, *scene.band)
    out = Path(args.out or f"runs/{args.scenario}-{'on' if on else 'off'}-seed{args.seed}")
    out.mkdir(parents=True, exist_ok=True)
    for name, episode in run.episodes.items():
        episode.to_csv(out / f"{name}.csv")
    summary = {
        "scenario": args.scenario,
        "behaviours": on,
        "seed": args.seed,
        "fleet": run.metrics,
        "band": {"lo": scene.band[0], "hi": scene.band[1], "quantity": scene.label, **held},
        "chairs": {name: episode.metrics for name, episode in run.episodes.items()},
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    title = f"{args.scenario}, behaviours {'on' if on else 'off'} (seed {args.seed})"
    fig = group_scenario_figure(scene, fleet, run, values, title)
    save_figure(fig, out / "figure.png")
    for name, episode in run.episodes.items():
        m = episode.metrics
        print(
            f"{name}: {m['reason']} after {m['time']:.2f} s, min clearance "
            f"{m['min_clearance']:.3f} m, {m['collisions']} collisions, a behaviour gave way "
            f"in {m['slack_ticks']} ticks"
        )
    lo, hi = scene.band
    print(
        f"{scene.label}: within [{lo:g}, {hi:g}] ± 0.05 for {100 * held['inside']:.1f}% of the "
        f"ticks after first reaching it, between {held['min']:.2f} and {held['max']:.2f}"
    )
    csvs = ", ".join(f"{name}.csv" for name in run.episodes)
    print(f"wrote {out}/ {csvs}, summary.json, figure.png")
    return 0


def _cmd_study(args: argparse.Namespace) -> int:
    from qpshare.apps.study import run_study

    out = run_study(
        args.out,
        families=args.families,
        episodes=args.episodes,
        users=args.users,
        coordinators=args.coordinators,
        workers=args.workers,
        seed=args.seed,
        progress=not args.quiet,
    )
    print(f"wrote {out}")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from qpshare.apps import bench

    if args.what in ("navfn", "all"):
        print(bench.bench_navfn(size=args.size, repeats=args.repeats).report())
    if args.what in ("scan", "all"):
        r = bench.bench_scan()
        print(
            "one 361-beam laser scan, 1000 x 1000 grid at 5 cm, 8 m, 10 moving circles and "
            "40 segments (median µs):"
        )
        print(f"  qpshare Laser.scan      {r['qpshare'] * 1e6:9.1f}  (target <= 150)")
        print(f"  numpy exact traversal   {r['numpy'] * 1e6:9.1f}")
        print(f"  ratio numpy / qpshare   {r['ratio']:9.1f}x (target >= 10x)")
    if args.what in ("solvers", "all"):
        print(bench.solvers_report(bench.bench_solvers(n=args.problems)))
        print("coordinators, median µs per decision on the same random ticks:")
        for name, t in bench.bench_coordinators(n=args.problems).items():
            print(f"  {name:20s} {t * 1e6:8.1f}")
    if args.what in ("behaviours", "all"):
        print(
            "behaviours, median µs (closed loop: the user, tick and decision of a control tick; "
            "the rest: per call on the same random ticks):"
        )
        for name, t in bench.bench_behaviours(n=args.problems).items():
            print(f"  {name:38s} {t * 1e6:8.1f}")
    if args.what in ("tick", "all"):
        parts = bench.bench_tick(args.scenario)
        ticks = int(parts.pop("ticks"))
        print(
            f"one control tick of {args.scenario} ({ticks} ticks, median µs; target <= 300 "
            "for the whole tick):"
        )
        for name, t in parts.items():
            print(f"  {name:12s} {t * 1e6:8.1f}")
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="qpshare",
        description="Optimization-based shared control of a robotic wheelchair.",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    nav = sub.add_parser("navfn", help="draw the navigation function of a map (the paper's Fig. 7)")
    nav.add_argument(
        "map",
        nargs="?",
        help="ROS map_server YAML file, built-in map or scenario name (default paper_room)",
    )
    nav.add_argument(
        "--goal", nargs=2, type=float, metavar=("X", "Y"), help="goal [m] (the scenario's)"
    )
    nav.add_argument(
        "--start",
        nargs=2,
        type=float,
        metavar=("X", "Y"),
        help="check that this start can reach the goal",
    )
    nav.add_argument("--radius", type=float, default=0.35, help="chair radius [m] (0.35)")
    nav.add_argument(
        "--clearance-weight",
        type=float,
        default=0.0,
        help="extra cost near walls, 0 for path length (0)",
    )
    nav.add_argument("--out", help="output image (navfn_<map>.png)")
    nav.set_defaults(func=_cmd_navfn)

    run = sub.add_parser("run", help="run a scenario and write its log, summary and plot")
    run.add_argument(
        "scenario",
        nargs="?",
        default="paper_room",
        help="built-in scenario name or scenario YAML file (paper_room)",
    )
    run.add_argument(
        "--coordinator",
        help="paper, qp, qp-paper, qp-limits or qp-barrier "
        "(default: the scenario's own, qp for the built-ins)",
    )
    run.add_argument("--backend", help="QP backend (see `qpshare bench solvers`)")
    run.add_argument("--seed", type=int, help="seed (default: the scenario's)")
    run.add_argument("--out", help="output folder (runs/<scenario>-<coordinator>-seed<N>)")
    run.add_argument("--animate", metavar="FILE", help="also write an animation (.gif or .mp4)")
    run.set_defaults(func=_cmd_run)

    info = sub.add_parser("map-info", help="a map's size, extents, free area, reachable goals")
    info.add_argument("map", help="ROS map_server YAML file or built-in map name")
    info.add_argument("--radius", type=float, default=0.35, help="chair radius [m] (0.35)")
    info.add_argument("--goals", type=int, default=5, help="goals to suggest (5)")
    info.set_defaults(func=_cmd_map_info)

    from qpshare.apps.drive.cli import add_drive_parser

    add_drive_parser(sub).set_defaults(func=_cmd_drive)

    from qpshare.sim.groups import GROUP_SCENARIOS

    group = sub.add_parser(
        "group", help="run a group scenario: a chair following a caregiver, or two in formation"
    )
    group.add_argument("scenario", choices=sorted(GROUP_SCENARIOS))
    group.add_argument(
        "--no-behaviours", action="store_true", help="the same run without the behaviours"
    )
    group.add_argument("--seed", type=int, default=0, help="seed (0)")
    group.add_argument("--out", help="output folder (runs/<scenario>-<on|off>-seed<N>)")
    group.set_defaults(func=_cmd_group)

    from qpshare.apps.study import FAMILIES, STUDY_COORDINATORS, USERS

    study = sub.add_parser("study", help="run or resume the QP-vs-paper comparison study")
    study.add_argument("--out", default="runs/study.csv", help="CSV of results (runs/study.csv)")
    study.add_argument("--episodes", type=int, default=200, help="episodes per map family (200)")
    study.add_argument("--families", nargs="+", default=list(FAMILIES), choices=list(FAMILIES))
    study.add_argument("--users", nargs="+", default=list(USERS), choices=list(USERS))
    study.add_argument("--coordinators", nargs="+", default=list(STUDY_COORDINATORS))
    study.add_argument("--workers", type=int, help="processes (all cores)")
    study.add_argument("--seed", type=int, default=0, help="seed of the study (0)")
    study.add_argument("--quiet", action="store_true", help="no progress bar")
    study.set_defaults(func=_cmd_study)

    bench = sub.add_parser("bench", help="measure speed against baselines run alongside")
    bench.add_argument(
        "what",
        nargs="?",
        default="all",
        choices=("navfn", "scan", "solvers", "behaviours", "tick", "all"),
    )
    bench.add_argument("--problems", type=int, default=300, help="QPs per size (300)")
    bench.add_argument("--scenario", default="paper_room", help="scenario of the tick (paper_room)")
    bench.add_argument("--size", type=int, default=2000, help="grid cells per side (2000)")
    bench.add_argument("--repeats", type=int, default=5, help="timed repeats (5)")
    bench.set_defaults(func=_cmd_bench)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line.

    Args:
        argv: Arguments without the program name; ``sys.argv[1:]`` by default.

    Returns:
        The exit status.
    """
    args = _parser().parse_args(argv)
    try:
        return int(args.func(args))
    except (QPShareError, ValueError, OSError) as exc:
        print(f"qpshare: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
