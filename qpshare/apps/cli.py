"""The ``qpshare`` command line: ``navfn``, ``bench`` (and more as the library grows).

Errors of qpshare (:class:`~qpshare.errors.QPShareError`) and bad arguments end in a one-line
message on standard error and exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from qpshare import __version__
from qpshare.errors import QPShareError
from qpshare.jsonio import write_json
from qpshare.planning.builtin_maps import BUILTIN_MAPS, builtin_map
from qpshare.planning.grid import OccupancyGrid
from qpshare.planning.mapfile import load_map

if TYPE_CHECKING:
    from qpshare.sim.scenarios import Scenario

__all__ = ["main"]


def _seed(text: str) -> int:
    """A seed: a non-negative integer (argparse names the option in its error)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {value}")
    return value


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


def _run_name(scenario: str) -> str:
    """A run is named after the scenario's file (or built-in name), never its YAML ``name:``."""
    from qpshare.sim.scenarios import BUILTIN_SCENARIOS

    return scenario if scenario in BUILTIN_SCENARIOS else Path(scenario).stem


def _source(scenario: Scenario) -> str:
    return str(Path(scenario.source).resolve()) if scenario.source else scenario.name


def _check_out_folder(out: Path, source: str, *, given: bool) -> None:
    """Refuse an output that is a file, or a folder holding another scenario's results."""
    if out.exists() and not out.is_dir():
        raise QPShareError(f"--out: {out} is a file; expected a folder")
    summary = out / "summary.json"
    if not summary.is_file():
        return
    try:
        previous = json.loads(summary.read_text()).get("source")
    except (json.JSONDecodeError, AttributeError, UnicodeDecodeError):
        previous = None
    if previous is not None and previous != source:
        option = "another --out" if given else "--out DIR"
        raise QPShareError(
            f"{out} holds the results of {previous}, not of {source}; choose {option}"
        )


def _cmd_map_info(args: argparse.Namespace) -> int:
    from qpshare.apps.mapinfo import map_info

    print(map_info(_load_grid(args.map)[0], args.radius, args.goals).report())
    return 0


def _cmd_drive(args: argparse.Namespace) -> int:
    from qpshare.apps.drive.cli import run_drive_command

    return run_drive_command(args)


def _cmd_run(args: argparse.Namespace) -> int:
    from qpshare.apps.plotting import (
        animate_run,
        animation_writer,
        save_figure,
        trajectory_figure,
    )
    from qpshare.sim.scenarios import COORDINATORS, load_scenario

    if args.animate:
        animation_writer(args.animate, fps=10)  # refuse a format it cannot write before the run
    scenario = load_scenario(args.scenario)
    label = "scenario"
    if args.coordinator is not None:
        spec = dict(COORDINATORS[args.coordinator])
        label = args.coordinator
    else:
        spec = dict(scenario.coordinator_spec)
        names = [k for k, v in COORDINATORS.items() if v == spec]  # "qp" is also "qp+map"
        label = min(names, key=len) if names else "scenario"
    if args.backend is not None:
        if spec.get("type") != "qp":
            raise QPShareError("--backend applies to a QP coordinator only")
        spec["backend"] = args.backend
    scenario = scenario.with_coordinator(spec)
    seed = scenario.seed if args.seed is None else args.seed
    out = Path(args.out or f"runs/{_run_name(args.scenario)}-{label}-seed{seed}")
    _check_out_folder(out, _source(scenario), given=args.out is not None)
    sim = scenario.simulator()
    episode = sim.run(seed)
    out.mkdir(parents=True, exist_ok=True)
    episode.to_csv(out / "trajectory.csv")
    write_json(
        out / "summary.json",
        {
            "scenario": scenario.name,
            "source": _source(scenario),
            "coordinator": label,
            "seed": seed,
            "metrics": episode.metrics,
        },
    )
    fig = trajectory_figure(
        sim.world,
        episode,
        goal=scenario.goal,
        plan=scenario.planned_path(),
        title=f"{scenario.name}, {label}: {episode.metrics['reason']}",
    )
    save_figure(fig, out / "trajectory.png")
    if args.animate:
        written = animate_run(
            scenario.simulator(), args.animate, seed=seed, goal=scenario.goal, progress=True
        )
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
    write_json(out / "summary.json", summary)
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
    from qpshare.apps.study import run_study, study_options, summary_path

    given = {k: getattr(args, k) for k in ("out", "episodes", "families", "users", "seed")}
    given |= {k: getattr(args, k) for k in ("coordinators", "time_limit", "scheduler", "workers")}
    options = study_options(args.file, given, parquet=args.parquet)
    out = run_study(**options, force_new=args.force_new, progress=not args.quiet)
    print(summary_path(out).read_text().split("\n", 2)[2], end="")
    written = [out, summary_path(out)]
    if options["parquet"]:
        written.append(out.with_suffix(".parquet"))
    print("wrote " + ", ".join(map(str, written)))
    return 0


def _cmd_replay(args: argparse.Namespace) -> int:
    from qpshare.apps.replay.command import run

    return run(args)


def _measuring(what: str) -> None:
    print(f"measuring {what} ...", file=sys.stderr, flush=True)


def _cmd_bench(args: argparse.Namespace) -> int:
    from qpshare.apps import bench

    if args.what in ("navfn", "all"):
        _measuring("the navigation function")
        print(bench.bench_navfn(size=args.size, repeats=args.repeats).report())
    if args.what in ("scan", "all"):
        _measuring("the laser scan")
        r = bench.bench_scan()
        print(
            "one 361-beam laser scan, 1000 x 1000 grid at 5 cm, 8 m, 10 moving circles and "
            "40 segments (median µs):"
        )
        print(f"  qpshare Laser.scan      {r['qpshare'] * 1e6:9.1f}  (target <= 150)")
        print(f"  numpy exact traversal   {r['numpy'] * 1e6:9.1f}")
        print(f"  ratio numpy / qpshare   {r['ratio']:9.1f}x (target >= 10x)")
    if args.what in ("solvers", "all"):
        _measuring("the QP backends")
        print(bench.solvers_report(bench.bench_solvers(n=args.problems, progress=True)))
        print(bench.coordinators_report(bench.bench_coordinators(n=args.problems)))
    if args.what in ("behaviours", "all"):
        _measuring("the behaviours")
        print(
            "behaviours, median µs (closed loop: the user, tick and decision of a control tick; "
            "the rest: per call on the same random ticks):"
        )
        for name, t in bench.bench_behaviours(n=args.problems).items():
            print(f"  {name:38s} {t * 1e6:8.1f}")
    if args.what in ("tick", "all"):
        _measuring("the control tick")
        print(bench.tick_report(bench.bench_tick(args.scenario), args.scenario))
    if args.what in ("replay", "all"):
        _measuring("the replay of a recording")
        from qpshare.apps.replay.bench import bench_replay, bench_report

        print(bench_report(bench_replay()))
    if args.what in ("replan", "all"):
        _measuring("replanning after a new obstacle")
        from qpshare.apps.bench.replan import report

        print(report())
    return 0


BENCHMARKS = {
    "navfn": "navigation function against scipy's distance transform and csgraph Dijkstra",
    "scan": "one laser scan against an exact numpy grid traversal",
    "solvers": "QP backends at several sizes, and the coordinators' decisions",
    "behaviours": "behaviour rows, symbolic and by hand, and decisions with behaviours",
    "tick": "the parts of one control tick of a scenario",
    "replay": "replaying a 361-beam CARMEN log: parse, tick and decision, in scans per second",
    "replan": "repairing phi after a new obstacle on nav2_warehouse against a rebuild and scipy",
}


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="qpshare",
        description="Optimization-based shared control of a robotic wheelchair.",
    )
    parser.add_argument("--version", action="version", version=f"qpshare {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    nav = sub.add_parser("navfn", help="draw the navigation function of a map (the paper's Fig. 7)")
    nav.add_argument(
        "map",
        nargs="?",
        help="ROS map_server YAML file, built-in map or scenario name (default paper_room)",
    )
    nav.add_argument(
        "--goal",
        nargs=2,
        type=float,
        metavar=("X", "Y"),
        help="goal [m] (default: the built-in scenario's; required with a map file)",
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

    from qpshare.sim.scenarios import BUILTIN_SCENARIOS, COORDINATORS

    run = sub.add_parser("run", help="run a scenario and write its log, summary and plot")
    run.add_argument(
        "scenario",
        nargs="?",
        default="paper_room",
        help=f"built-in scenario ({', '.join(BUILTIN_SCENARIOS)}) or a scenario YAML file "
        "(paper_room)",
    )
    run.add_argument(
        "--coordinator",
        choices=sorted(COORDINATORS),
        help="coordinator by name (default: the scenario's own, qp for the built-ins)",
    )
    run.add_argument("--backend", help="QP backend (see `qpshare bench solvers`)")
    run.add_argument("--seed", type=_seed, help="seed, a non-negative integer (the scenario's)")
    run.add_argument("--out", help="output folder (runs/<scenario file>-<coordinator>-seed<N>)")
    run.add_argument(
        "--animate",
        metavar="FILE",
        help="also write an animation: .gif (pillow) or .mp4 (needs ffmpeg on the PATH)",
    )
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
    group.add_argument("--seed", type=_seed, default=0, help="seed (0)")
    group.add_argument("--out", help="output folder (runs/<scenario>-<on|off>-seed<N>)")
    group.set_defaults(func=_cmd_group)

    from qpshare.apps.study import FAMILIES, STUDY_COORDINATORS, USERS, count_argument

    study = sub.add_parser("study", help="run or resume the QP-vs-paper comparison study")
    study.add_argument("--file", help="study file (YAML): families, users, grids...; options win")
    study.add_argument("--out", help="CSV of results (runs/study.csv)")
    study.add_argument("--episodes", type=count_argument, help="episodes per map family (200)")
    study.add_argument("--families", nargs="+", choices=list(FAMILIES))
    study.add_argument("--users", nargs="+", choices=list(USERS))
    study.add_argument("--coordinators", nargs="+", help=f"({' '.join(STUDY_COORDINATORS)})")
    study.add_argument("--seed", type=_seed, help="seed of the study (0)")
    study.add_argument(
        "--time-limit", type=float, metavar="S", help="cap on each episode's duration [s]"
    )
    study.add_argument(
        "--scheduler",
        metavar="local|ADDRESS",
        help="a Dask cluster of this machine (local, the default) or a scheduler's address "
        "(tcp://host:8786); serial runs in this process",
    )
    study.add_argument(
        "--workers", type=count_argument, help="worker processes of local (all cores)"
    )
    study.add_argument(
        "--force-new", action="store_true", help="start a new file over an existing one"
    )
    study.add_argument("--parquet", action="store_true", help="also write a Parquet copy")
    study.add_argument("--quiet", action="store_true", help="no progress bar")
    study.set_defaults(func=_cmd_study)

    from qpshare.apps.replay.command import add_arguments as replay_arguments

    replay = sub.add_parser("replay", help="replay a CARMEN log or a ROS bag through a coordinator")
    replay_arguments(replay)
    replay.set_defaults(func=_cmd_replay)

    bench = sub.add_parser(
        "bench",
        help="measure speed against baselines run alongside",
        description="Each figure is a median, reported beside a baseline timed in the same run.",
    )
    bench.add_argument(
        "what",
        nargs="?",
        default="all",
        choices=(*BENCHMARKS, "all"),
        help="; ".join(f"{k}: {v}" for k, v in BENCHMARKS.items()) + "; all: every one (all)",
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
