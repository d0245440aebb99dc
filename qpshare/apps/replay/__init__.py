"""Replay recorded laser data through the coordinators: CARMEN logs and ROS 1 / ROS 2 bags.

One job per module: :mod:`.recording` (frames, stamps, commands from poses, the reader by file
type), :mod:`.carmen` (with :mod:`.carmen_lines`) and :mod:`.rosbag` (the readers),
:mod:`.rosbag_write` (the bag writer), :mod:`.geometry` (the recorded robot), :mod:`.run` (the
replay loop, the per-scan CSV and ``summary.json``), :mod:`.output` (what a replay writes; its
figure is :func:`qpshare.apps.plotting.replay_figure`), :mod:`.bench` (replay speed) and
:mod:`.command` (``qpshare replay``).  The names below are imported lazily.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from qpshare._exports import lazy_exports

_NAMES = {
    "Frame": ".recording",
    "Geometry": ".geometry",
    "ROBOTS": ".geometry",
    "Recording": ".recording",
    "ReplayResult": ".run",
    "bench_replay": ".bench",
    "parse_geometry": ".geometry",
    "read_bag": ".rosbag",
    "read_carmen": ".carmen",
    "read_recording": ".reader",
    "replay": ".run",
    "write_bag": ".rosbag_write",
    "write_commands": ".rosbag_write",
    "write_replay": ".output",
}

__all__ = [
    "ROBOTS",
    "Frame",
    "Geometry",
    "Recording",
    "ReplayResult",
    "bench_replay",
    "parse_geometry",
    "read_bag",
    "read_carmen",
    "read_recording",
    "replay",
    "write_bag",
    "write_commands",
    "write_replay",
]

__getattr__, __dir__ = lazy_exports(__name__, _NAMES)

if TYPE_CHECKING:
    from qpshare.apps.replay.bench import bench_replay
    from qpshare.apps.replay.carmen import read_carmen
    from qpshare.apps.replay.geometry import ROBOTS, Geometry, parse_geometry
    from qpshare.apps.replay.output import write_replay
    from qpshare.apps.replay.reader import read_recording
    from qpshare.apps.replay.recording import Frame, Recording
    from qpshare.apps.replay.rosbag import read_bag
    from qpshare.apps.replay.rosbag_write import write_bag, write_commands
    from qpshare.apps.replay.run import ReplayResult, replay
