"""Write ROS 1 and ROS 2 bags through ``rosbags``: a replay's commands, or any recording.

:func:`write_commands` puts a replay's filtered commands (and the user's) in a new bag;
:func:`write_bag` turns any recording (a CARMEN log, say) into a bag a ROS tool can play.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from qpshare.apps.replay.recording import Recording
from qpshare.apps.replay.rosbag import JOY, LASER, ODOMETRY, TF, TWIST, TWIST_STAMPED
from qpshare.errors import RecordingError

if TYPE_CHECKING:
    from qpshare.apps.replay.run import ReplayResult

__all__ = ["write_bag", "write_commands"]


class _Writer:
    """One bag being written, ROS 1 or ROS 2, with the message types of its store."""

    def __init__(self, path: Path, storage: str) -> None:
        from rosbags import rosbag1, rosbag2
        from rosbags.typesys import Stores, get_typestore

        self.ros1 = path.suffix == ".bag"
        self.ts = get_typestore(Stores.ROS1_NOETIC if self.ros1 else Stores.ROS2_HUMBLE)
        if TF not in self.ts.types:  # ROS 1's store lacks tf2_msgs
            from rosbags.typesys import get_types_from_msg

            self.ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", TF))
        if path.exists():
            raise RecordingError(path, None, "exists already: the bag writer does not overwrite")
        if self.ros1:
            self.w: Any = rosbag1.Writer(path)
        else:
            if storage not in ("sqlite3", "mcap"):
                raise ValueError(f"storage: expected sqlite3 or mcap, got {storage!r}")
            plugin = (
                rosbag2.StoragePlugin.MCAP if storage == "mcap" else rosbag2.StoragePlugin.SQLITE3
            )
            self.w = rosbag2.Writer(path, version=9, storage_plugin=plugin)
        self.w.open()
        self.cons: dict[str, Any] = {}
        self.seq = 0

    def type(self, name: str) -> Any:
        return self.ts.types[name]

    def header(self, t: float, frame: str) -> Any:
        sec = math.floor(t)
        stamp = self.type("builtin_interfaces/msg/Time")(
            sec=int(sec), nanosec=min(int(round((t - sec) * 1e9)), 999_999_999)
        )
        self.seq += 1
        extra = {"seq": self.seq} if self.ros1 else {}
        return self.type("std_msgs/msg/Header")(**extra, stamp=stamp, frame_id=frame)

    def write(self, topic: str, msg: Any, t: float) -> None:
        name = msg.__msgtype__
        if topic not in self.cons:
            self.cons[topic] = self.w.add_connection(topic, name, typestore=self.ts)
        data = self.ts.serialize_ros1(msg, name) if self.ros1 else self.ts.serialize_cdr(msg, name)
        self.w.write(self.cons[topic], int(round(t * 1e9)), data)

    def vector(self, x: float = 0.0, y: float = 0.0, z: float = 0.0) -> Any:
        return self.type("geometry_msgs/msg/Vector3")(x=x, y=y, z=z)

    def quaternion(self, yaw: float) -> Any:
        return self.type("geometry_msgs/msg/Quaternion")(
            x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw)
        )

    def twist(self, v: float, w: float) -> Any:
        return self.type(TWIST)(linear=self.vector(v), angular=self.vector(z=w))

    def twist_stamped(self, t: float, frame: str, v: float, w: float) -> Any:
        return self.type(TWIST_STAMPED)(header=self.header(t, frame), twist=self.twist(v, w))

    def transform(self, t: float, parent: str, child: str, pose: Sequence[float]) -> Any:
        tr = self.type("geometry_msgs/msg/Transform")(
            translation=self.vector(pose[0], pose[1]), rotation=self.quaternion(pose[2])
        )
        return self.type("geometry_msgs/msg/TransformStamped")(
            header=self.header(t, parent), child_frame_id=child, transform=tr
        )

    def close(self) -> None:
        self.w.close()


def _bag_times(stamps: Sequence[float]) -> list[float]:
    """Stamps usable as bag times: recorded ones, or from 1 s on when they start before 0."""
    shift = 0.0 if not len(stamps) or stamps[0] >= 0.0 else 1.0 - stamps[0]
    return [t + shift for t in stamps]


def write_commands(
    result: ReplayResult,
    path: str | Path,
    *,
    storage: Literal["sqlite3", "mcap"] | str = "sqlite3",
    topic: str = "/qpshare/cmd_vel",
    frame: str = "base_link",
) -> Path:
    """Write a replay's commands to a new bag: the coordinator's and the user's, per scan.

    ``topic`` carries the filtered command and ``topic + "_user"`` the user's, both
    ``geometry_msgs/TwistStamped`` stamped with the scan's stamp.

    Args:
        result: The replay.
        path: A ``.bag`` file (ROS 1) or a new folder (ROS 2).
        storage: ``sqlite3`` or ``mcap`` (ROS 2).
        topic: Topic of the filtered commands.
        frame: Frame of the commands.

    Returns:
        The bag's path.

    Raises:
        RecordingError: The path exists already.
    """
    p = Path(path)
    w = _Writer(p, storage)
    try:
        t = result.table
        for stamp, v, om, uv, uw in zip(
            _bag_times(t["stamp"].tolist()),
            t["v"].tolist(),
            t["omega"].tolist(),
            t["user_v"].tolist(),
            t["user_omega"].tolist(),
            strict=True,
        ):
            w.write(topic, w.twist_stamped(stamp, frame, v, om), stamp)
            w.write(topic + "_user", w.twist_stamped(stamp, frame, uv, uw), stamp)
    finally:
        w.close()
    return p


def write_bag(
    recording: Recording,
    path: str | Path,
    *,
    storage: Literal["sqlite3", "mcap"] | str = "sqlite3",
    command: Literal["twist", "twist_stamped", "joy"] = "twist",
    pose: Literal["odometry", "tf"] = "odometry",
    v_max: float = 1.0,
    d: float = 0.25,
) -> Path:
    """Write a recording (a CARMEN log, say) as a bag: LaserScan, the commands, the pose.

    Topics: ``/scan`` (frame ``laser``); the user's commands on ``/cmd_vel`` (Twist or
    TwistStamped) or ``/joy`` (a stick that asks for the same velocity of q on a robot whose
    full deflection is ``v_max`` and whose q is ``d`` ahead of the axle: ``axes[1] = v/v_max``,
    ``axes[0] = d ω/v_max``); ``/odom`` (Odometry of ``base_link`` in ``odom``, its twist the
    velocity the replay of the recording assumes at the scan) or ``/tf`` (``odom`` →
    ``base_link``); ``/tf_static`` (``base_link`` → ``laser``: the recording's mount).  The
    commands and poses are written a microsecond before their scan.

    Args:
        recording: The recording.
        path: A ``.bag`` file (ROS 1) or a new folder (ROS 2).
        storage: ``sqlite3`` or ``mcap`` (ROS 2).
        command: How the commands are written.
        pose: How the pose is written.
        v_max: Full-scale speed of the Joy axes [m/s] (``command="joy"``).
        d: Offset of q ahead of the axle [m] (``command="joy"``).

    Returns:
        The bag's path.

    Raises:
        RecordingError: The path exists already.
    """
    p = Path(path)
    w = _Writer(p, storage)
    mount = recording.laser.get("mount") or [0.0, 0.0, 0.0]
    try:
        frames = recording.frames
        times = _bag_times([f.stamp for f in frames])
        t0 = times[0] if times else 0.0
        tf_static = w.type(TF)(transforms=[w.transform(t0, "base_link", "laser", mount)])
        w.write("/tf_static", tf_static, t0 - 1e-3)
        LaserScan = w.type(LASER)
        previous: tuple[float, float] | None = None
        for f, t in zip(frames, times, strict=True):
            velocity = f.velocity or previous or f.user or (0.0, 0.0)
            previous = f.user
            a = f.scan.angles
            inc = float(a[1] - a[0]) if len(a) > 1 else 0.0
            user = f.user or (0.0, 0.0)
            if command == "twist":
                w.write("/cmd_vel", w.twist(*user), t - 1e-6)
            elif command == "twist_stamped":
                w.write("/cmd_vel", w.twist_stamped(t, "base_link", *user), t - 1e-6)
            else:
                stick = f.stick or (user[0] / v_max, d * user[1] / v_max)
                joy = w.type(JOY)(
                    header=w.header(t, ""),
                    axes=np.array([stick[1], stick[0]], dtype=np.float32),
                    buttons=np.zeros(0, dtype=np.int32),
                )
                w.write("/joy", joy, t - 1e-6)
            x, y, th = f.pose
            if pose == "odometry":
                cov = np.zeros(36)
                odom = w.type(ODOMETRY)(
                    header=w.header(t, "odom"),
                    child_frame_id="base_link",
                    pose=w.type("geometry_msgs/msg/PoseWithCovariance")(
                        pose=w.type("geometry_msgs/msg/Pose")(
                            position=w.type("geometry_msgs/msg/Point")(x=x, y=y, z=0.0),
                            orientation=w.quaternion(th),
                        ),
                        covariance=cov,
                    ),
                    twist=w.type("geometry_msgs/msg/TwistWithCovariance")(
                        twist=w.twist(*velocity), covariance=cov
                    ),
                )
                w.write("/odom", odom, t - 1e-6)
            else:
                w.write(
                    "/tf",
                    w.type(TF)(transforms=[w.transform(t, "odom", "base_link", f.pose)]),
                    t - 1e-6,
                )
            ranges = f.scan.ranges
            scan = LaserScan(
                header=w.header(t, "laser"),
                angle_min=float(a[0]) if len(a) else 0.0,
                angle_max=float(a[-1]) if len(a) else 0.0,
                angle_increment=inc,
                time_increment=0.0,
                scan_time=0.0,
                range_min=float(f.scan.range_min),
                range_max=float(f.scan.range_max),
                ranges=ranges.astype(np.float32),
                intensities=np.zeros(0, dtype=np.float32),
            )
            w.write("/scan", scan, t)
    finally:
        w.close()
    return p
