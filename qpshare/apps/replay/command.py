"""``qpshare replay``: its options and what it prints (the CLI registers them from here)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from qpshare.errors import QPShareError

__all__ = ["add_arguments", "run"]

_BAG_ONLY = ("scan_topic", "command_topic", "pose_topic", "base_frame", "fixed_frame")
_CARMEN_ONLY = ("laser",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``qpshare replay``."""
    parser.add_argument(
        "recording", help="CARMEN log (plain or .gz), ROS 1 .bag, or ROS 2 bag folder"
    )
    parser.add_argument(
        "--coordinator", default="qp", help="paper, qp, qp-paper, qp-limits or qp-barrier (qp)"
    )
    parser.add_argument(
        "--chair",
        help="the robot: a preset (chair, pioneer), a YAML file, or KEY=VALUE,... "
        "(radius, d, v_max, omega_max, a_max, alpha_max, laser_offset, laser_left, "
        "laser_yaw_deg), optionally after a preset: pioneer,v_max=0.5 (default: chair)",
    )
    parser.add_argument("--out", help="output folder (runs/replay-<recording>-<coordinator>)")
    parser.add_argument(
        "--skip-bad",
        action="store_true",
        help="skip truncated or garbled lines (messages), counting them in the summary",
    )
    parser.add_argument("--period", type=float, help="seconds between scans, instead of stamps")
    parser.add_argument("--max-scans", type=int, help="replay only the first N scans")
    parser.add_argument(
        "--laser", help="CARMEN: auto, front, rear, FLASER, RLASER or ROBOTLASER1 (auto)"
    )
    parser.add_argument("--scan-topic", help="bag: the LaserScan topic, if there are several")
    parser.add_argument(
        "--command-topic", help="bag: the Twist, TwistStamped or Joy topic, if there are several"
    )
    parser.add_argument(
        "--pose-topic", help="bag: the Odometry topic if there are several, or 'tf' for TF"
    )
    parser.add_argument("--base-frame", help="bag: the robot's base frame in TF")
    parser.add_argument("--fixed-frame", help="bag: the world frame in TF (its root)")
    parser.add_argument(
        "--write-bag",
        metavar="PATH",
        help="also write the filtered commands as a bag (.bag: ROS 1, else a ROS 2 folder)",
    )
    parser.add_argument(
        "--bag-storage", default="sqlite3", choices=("sqlite3", "mcap"), help="ROS 2 storage"
    )
    parser.add_argument("--no-figure", action="store_true", help="do not draw replay.png")


def run(args: argparse.Namespace) -> int:
    """Run ``qpshare replay`` with parsed arguments; the exit status."""
    from qpshare.apps.replay.geometry import parse_geometry
    from qpshare.apps.replay.output import write_replay
    from qpshare.apps.replay.reader import read_recording
    from qpshare.apps.replay.rosbag import is_bag
    from qpshare.apps.replay.run import replay

    geometry = parse_geometry(args.chair)
    bag = is_bag(args.recording)
    options: dict[str, Any] = {"skip_bad": args.skip_bad, "period": args.period}
    if args.max_scans is not None:
        if args.max_scans < 1:
            raise QPShareError("--max-scans: expected a positive number of scans")
        options["max_frames"] = args.max_scans
    for key in (*_BAG_ONLY, *_CARMEN_ONLY):
        value = getattr(args, key)
        if value is None:
            continue
        if bag != (key in _BAG_ONLY):
            what = "ROS bags" if key in _BAG_ONLY else "CARMEN logs"
            raise QPShareError(f"--{key.replace('_', '-')} applies to {what} only")
        options[key] = value
    recording = read_recording(args.recording, mount=geometry.mount, **options)
    result = replay(recording, coordinator=args.coordinator, chair=geometry)
    name = Path(args.recording.rstrip("/")).name.split(".")[0]
    out = Path(args.out or f"runs/replay-{name}-{args.coordinator}")
    written = write_replay(
        result, out, figure=not args.no_figure, bag=args.write_bag, bag_storage=args.bag_storage
    )
    s = result.summary
    reasons = ", ".join(f"{k} {v}" for k, v in sorted(s["stop_reasons"].items())) or "none"
    print(
        f"{name} ({recording.kind}, {s['scans']} scans, {s['moving']} moving), "
        f"{result.coordinator} on {geometry.name}: {100 * s['modified']:.1f}% of the commands "
        f"modified, {100 * s['material']:.1f}% materially, {100 * s['stopped']:.1f}% stopped "
        f"({reasons}; {s['stops_with_return_inside']} with a return inside the disc)"
    )
    print(
        f"decision {s['decide_p50_us']:.0f} µs median, {s['decide_p99_us']:.0f} µs p99; "
        f"stamps {s['stamps']['regime']} ({s['stamps']['backwards']} backwards); "
        f"{s['bad_lines']} bad lines skipped"
    )
    print("wrote " + ", ".join(str(p) for p in written))
    return 0
