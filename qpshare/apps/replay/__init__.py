"""Replay recorded laser data through the coordinators: CARMEN logs and ROS 1 / ROS 2 bags.

One job per module: :mod:`.recording` (frames, stamps, commands from poses, the reader by file
type), :mod:`.carmen` and :mod:`.rosbag` (the readers; the bag writer), :mod:`.geometry` (the
recorded robot), :mod:`.run` (the replay loop, the per-scan CSV and ``summary.json``),
:mod:`.figure` (the only one that draws), :mod:`.bench` (replay speed) and :mod:`.command`
(``qpshare replay``).  The names below are imported lazily.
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
    "read_recording": ".recording",
    "replay": ".run",
    "replay_figure": ".figure",
    "write_bag": ".rosbag",
    "write_commands": ".rosbag",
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
    "replay_figure",
    "write_bag",
    "write_commands",
]

__getattr__, __dir__ = lazy_exports(__name__, _NAMES)

if TYPE_CHECKING:
    from qpshare.apps.replay.bench import bench_replay
    from qpshare.apps.replay.carmen import read_carmen
    from qpshare.apps.replay.figure import replay_figure
    from qpshare.apps.replay.geometry import ROBOTS, Geometry, parse_geometry
    from qpshare.apps.replay.recording import Frame, Recording, read_recording
    from qpshare.apps.replay.rosbag import read_bag, write_bag, write_commands
    from qpshare.apps.replay.run import ReplayResult, replay
