"""The ``qpshare drive`` subcommand's arguments and its run (pygame is imported only to run)."""

from __future__ import annotations

import argparse
from typing import Any

from qpshare.errors import QPShareError

__all__ = ["add_drive_parser", "run_drive_command"]


def add_drive_parser(sub: Any) -> argparse.ArgumentParser:
    """Add ``drive`` to the subcommands ``sub`` (an argparse subparsers object)."""
    p: argparse.ArgumentParser = sub.add_parser(
        "drive",
        help="drive the chair yourself in a window (or replay an events file headless)",
    )
    p.add_argument(
        "target",
        nargs="?",
        default="paper_room",
        metavar="SCENARIO | MAP.yaml",
        help="built-in scenario or map name, scenario file or ROS map YAML (paper_room)",
    )
    p.add_argument(
        "--coordinator",
        help="coordinator to start with: paper, qp, qp-paper, qp-limits, qp-barrier or none "
        "(the stick straight to the chair); the scenario's own by default",
    )
    p.add_argument("--events", metavar="FILE", help="replay this events YAML headless")
    p.add_argument(
        "--out",
        help="output folder of events.yaml, trajectory.csv, summary.json, frame.png "
        "(runs/drive-<scenario>)",
    )
    p.add_argument(
        "--dead-zone", type=float, default=0.15, help="controller stick dead zone (0.15)"
    )
    return p


def run_drive_command(args: argparse.Namespace) -> int:
    """Run ``qpshare drive`` and print what it wrote."""
    try:
        import pygame  # noqa: F401
    except ImportError as exc:
        raise QPShareError('qpshare drive needs pygame: pip install "qpshare[drive]"') from exc
    from pathlib import Path

    from .events import load_events
    from .loop import drive

    events = None if args.events is None else load_events(args.events)
    out = Path(args.out or f"runs/drive-{Path(args.target).stem}")
    result = drive(
        args.target,
        coordinator=args.coordinator,
        events=events,
        out=out,
        dead_zone=args.dead_zone,
    )
    m = result.session.episode().metrics
    reached = sum(g["reached"] is not None for g in m["goals"])
    print(
        f"{result.session.scenario.name}: drove {m['time']:.2f} s, path {m['path_length']:.2f} m, "
        f"{reached} of {len(m['goals'])} goals reached, min clearance {m['min_clearance']:.3f} m, "
        f"{m['collisions']} collisions"
    )
    print(f"wrote {out}/{', '.join(p.name for p in result.paths.values())}")
    return 0
