"""Read any recording: a CARMEN log or a ROS 1 / ROS 2 bag, the reader chosen by the file."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from qpshare.apps.replay import carmen, rosbag
from qpshare.apps.replay.recording import Recording
from qpshare.errors import RecordingError

__all__ = ["read_recording"]


def read_recording(
    path: str | Path,
    *,
    skip_bad: bool = False,
    mount: tuple[float, float, float] | None = None,
    period: float | None = None,
    **options: Any,
) -> Recording:
    """Read a CARMEN log (plain or gzip) or a ROS 1 / ROS 2 bag, chosen by the file.

    A ``.bag`` file is a ROS 1 bag; a folder with ``metadata.yaml``, or a ``.db3`` / ``.mcap``
    file in one, is a ROS 2 bag; anything else is read as a CARMEN log.

    Args:
        path: The recording.
        skip_bad: Skip and count truncated or garbled lines (messages) instead of raising.
        mount: The laser's pose on the robot (ahead [m], left [m], yaw [rad]), overriding what
            the recording says (CARMEN ``PARAM robot_frontlaser_offset``, a bag's TF).
        period: Seconds between scans, overriding the recorded stamps.
        **options: Passed to :func:`~.carmen.read_carmen` or :func:`~.rosbag.read_bag`.

    Returns:
        The recording.

    Raises:
        RecordingError: The file is missing, truncated or garbled (naming the line), or has
            no laser scans.
    """
    p = Path(path)
    if not p.exists():
        raise RecordingError(p, None, "no such file or folder")
    if rosbag.is_bag(p):
        return rosbag.read_bag(p, skip_bad=skip_bad, mount=mount, period=period, **options)
    if p.is_dir():
        raise RecordingError(p, None, "a folder that is not a ROS 2 bag (no metadata.yaml)")
    return carmen.read_carmen(p, skip_bad=skip_bad, mount=mount, period=period, **options)
