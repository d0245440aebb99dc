"""Read ROS 1 and ROS 2 bags (sqlite3 and MCAP) through ``rosbags`` as a recording to replay.

A ``sensor_msgs/LaserScan`` topic; the user's command from a ``geometry_msgs/Twist`` or
``TwistStamped`` topic (``cmd_vel``: the latest at or before each scan, as it arrived, and
none when it is older than ``command_timeout``) or a ``sensor_msgs/Joy`` topic (a stick:
``axes[1]`` forward, ``axes[0]`` left by default); the pose from a ``nav_msgs/Odometry`` topic
(interpolated at the scan's stamp; its twist is the robot's measured velocity) or from TF
(``/tf``, ``/tf_static``: the chain from the root frame, or ``fixed_frame``, to the scan's
frame).  The laser's mount on the robot is TF's transform from the base frame (the
odometry's ``child_frame_id``, else ``base_footprint`` or ``base_link``) to the scan's frame.
Every topic is found by its type where there is a single candidate; where there are several,
the error names them and the option that picks one.  A bag without a command topic gets its
commands from the poses, as a CARMEN log does.  Writing bags is :mod:`.rosbag_write`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from qpshare.apps.replay.recording import Frame, Recording, commands_from_poses, repair_stamps
from qpshare.control.scan import Scan
from qpshare.errors import RecordingError

__all__ = [
    "COMMANDS",
    "JOY",
    "LASER",
    "ODOMETRY",
    "TF",
    "TWIST",
    "TWIST_STAMPED",
    "is_bag",
    "read_bag",
]

LASER = "sensor_msgs/msg/LaserScan"
TWIST = "geometry_msgs/msg/Twist"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
JOY = "sensor_msgs/msg/Joy"
ODOMETRY = "nav_msgs/msg/Odometry"
TF = "tf2_msgs/msg/TFMessage"
COMMANDS = (TWIST, TWIST_STAMPED, JOY)


def _bag_root(path: Path) -> Path | None:
    """The path rosbags opens for this file, or None when it is no bag."""
    if path.is_file() and path.suffix == ".bag":
        return path
    if path.is_dir() and (path / "metadata.yaml").is_file():
        return path
    if (
        path.is_file()
        and path.suffix in (".db3", ".mcap")
        and (path.parent / "metadata.yaml").is_file()
    ):
        return path.parent
    return None


def is_bag(path: str | Path) -> bool:
    """Whether the path is a bag: a ROS 1 ``.bag``, or a ROS 2 folder (or a file in one).

    A ROS 2 bag is a folder with ``metadata.yaml``; its ``.db3`` or ``.mcap`` file counts too.
    """
    return _bag_root(Path(path)) is not None


def _yaw(q: Any) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _stamp(header: Any, fallback_ns: int) -> float:
    sec, nsec = int(header.stamp.sec), int(header.stamp.nanosec)
    if sec == 0 and nsec == 0:
        return fallback_ns * 1e-9
    return sec + nsec * 1e-9


def _compose(
    a: tuple[float, float, float], b: tuple[float, float, float]
) -> tuple[float, float, float]:
    """The 2D transform a ∘ b."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2])


def _inverse(a: tuple[float, float, float]) -> tuple[float, float, float]:
    c, s = math.cos(a[2]), math.sin(a[2])
    return (-c * a[0] - s * a[1], s * a[0] - c * a[1], -a[2])


@dataclass
class _Series:
    """A pose (x, y, yaw) over time, interpolated linearly (yaw unwrapped), held at the ends."""

    t: list[float] = field(default_factory=list)
    x: list[float] = field(default_factory=list)
    y: list[float] = field(default_factory=list)
    yaw: list[float] = field(default_factory=list)
    _arrays: tuple[NDArray[np.float64], ...] | None = None

    def add(self, t: float, x: float, y: float, yaw: float) -> None:
        self.t.append(t)
        self.x.append(x)
        self.y.append(y)
        self.yaw.append(yaw)
        self._arrays = None

    def at(self, t: float) -> tuple[float, float, float]:
        if self._arrays is None:
            order = np.argsort(self.t, kind="stable")
            ts = np.asarray(self.t)[order]
            yaw = np.unwrap(np.asarray(self.yaw)[order])
            self._arrays = (ts, np.asarray(self.x)[order], np.asarray(self.y)[order], yaw)
        ts, xs, ys, yaws = self._arrays
        return (
            float(np.interp(t, ts, xs)),
            float(np.interp(t, ts, ys)),
            float(np.interp(t, ts, yaws)),
        )


@dataclass
class _Tree:
    """TF as 2D transforms: per child frame, its parent and the transform over time."""

    parent: dict[str, str] = field(default_factory=dict)
    edges: dict[str, _Series] = field(default_factory=dict)

    def add(self, parent: str, child: str, t: float, x: float, y: float, yaw: float) -> None:
        parent, child = parent.lstrip("/"), child.lstrip("/")
        self.parent[child] = parent
        self.edges.setdefault(child, _Series()).add(t, x, y, yaw)

    def chain(self, frame: str) -> list[str]:
        """The frame and its ancestors up to the root."""
        out = [frame.lstrip("/")]
        while out[-1] in self.parent and len(out) < 64:
            out.append(self.parent[out[-1]])
        return out

    def lookup(self, target: str, frame: str, t: float) -> tuple[float, float, float] | None:
        """The pose of ``frame`` in ``target`` at t, or None when target is not its ancestor."""
        chain = self.chain(frame)
        target = target.lstrip("/")
        if target not in chain:
            return None
        out = (0.0, 0.0, 0.0)
        for child in chain[: chain.index(target)]:
            out = _compose(self.edges[child].at(t), out)
        return out


@dataclass
class _Scan:
    index: int
    bag_ns: int
    stamp: float
    frame_id: str
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    ranges: NDArray[np.float32]


@dataclass
class _Bag:
    """What the pass over a bag's messages found."""

    root: Path
    kind: str
    scan_topic: str
    command_topic: str | None
    command_types: dict[str, str]
    odom_topic: str | None
    scans: list[_Scan] = field(default_factory=list)
    commands: list[tuple[int, float, float, bool]] = field(default_factory=list)  # ns, a, b, joy
    odom: _Series = field(default_factory=_Series)
    odom_velocity: list[tuple[float, float, float]] = field(default_factory=list)  # t, v, ω
    odom_child: str = ""
    tree: _Tree = field(default_factory=_Tree)
    bad: list[str] = field(default_factory=list)


def _choose(
    path: Path,
    kind: str,
    candidates: dict[str, str],
    given: str | None,
    option: str,
) -> str | None:
    if given is not None:
        if given not in candidates:
            raise RecordingError(
                path,
                None,
                f"no {kind} topic '{given}' in the bag (it has {sorted(candidates) or 'none'})",
            )
        return given
    if len(candidates) > 1:
        raise RecordingError(
            path,
            None,
            f"{len(candidates)} {kind} topics ({', '.join(sorted(candidates))}): "
            f"name one with {option}",
        )
    return next(iter(candidates), None)


def read_bag(
    path: str | Path,
    *,
    scan_topic: str | None = None,
    command_topic: str | None = None,
    pose_topic: str | None = None,
    base_frame: str | None = None,
    fixed_frame: str | None = None,
    mount: tuple[float, float, float] | None = None,
    joy_axes: tuple[int, int] = (1, 0),
    command_timeout: float = 0.5,
    skip_bad: bool = False,
    period: float | None = None,
    max_frames: int | None = None,
) -> Recording:
    """Read a ROS 1 or ROS 2 bag into frames (see the module docstring).

    Args:
        path: A ``.bag`` file, a ROS 2 bag folder, or the ``.db3`` / ``.mcap`` file in one.
        scan_topic: The LaserScan topic, when the bag has several.
        command_topic: The Twist, TwistStamped or Joy topic, when the bag has several.
        pose_topic: The Odometry topic, when the bag has several; ``"tf"`` for TF instead.
        base_frame: The robot's base frame (the axle) in TF.
        fixed_frame: The world frame of TF (its root by default).
        mount: The laser's pose on the robot (ahead [m], left [m], yaw [rad]), overriding TF.
        joy_axes: The Joy axes of (forward, left).
        command_timeout: A command older than this at a scan is no command [s].
        skip_bad: Leave out messages that cannot be read, counting them, instead of raising.
        period: Seconds between scans, overriding the stamps.
        max_frames: Read only the first this many scans.

    Returns:
        The recording.

    Raises:
        RecordingError: The bag cannot be opened, a message cannot be read (without
            ``skip_bad``), a topic is missing or ambiguous, or there is no scan.
    """
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    p = Path(path)
    root = _bag_root(p)
    if root is None:
        raise RecordingError(p, None, "not a ROS bag (a .bag file, or a folder with metadata.yaml)")
    try:
        reader = AnyReader([root], default_typestore=get_typestore(Stores.LATEST))
        reader.open()
    except Exception as exc:  # rosbags raises its own errors for every kind of damage
        raise RecordingError(root, None, f"cannot open the bag: {exc}") from None
    try:
        by_type: dict[str, dict[str, str]] = {}
        for con in reader.connections:
            by_type.setdefault(con.msgtype, {})[con.topic] = con.msgtype
        scans_t = _choose(root, "LaserScan", by_type.get(LASER, {}), scan_topic, "--scan-topic")
        if scans_t is None:
            raise RecordingError(root, None, "no sensor_msgs/LaserScan topic in the bag")
        commands = {t: m for k in COMMANDS for t, m in by_type.get(k, {}).items()}
        cmd_t = _choose(root, "command", commands, command_topic, "--command-topic")
        odoms = by_type.get(ODOMETRY, {})
        use_tf = pose_topic == "tf"
        odom_t = None if use_tf else _choose(root, "Odometry", odoms, pose_topic, "--pose-topic")
        tf_topics = set(by_type.get(TF, {}))
        wanted = {scans_t, *(t for t in (cmd_t, odom_t) if t)} | tf_topics
        cons = [c for c in reader.connections if c.topic in wanted]
        bag = _Bag(
            root, "ros1" if root.suffix == ".bag" else "ros2", scans_t, cmd_t, commands, odom_t
        )
        scans, tree = bag.scans, bag.tree
        stop_ns: int | None = None
        for number, (con, bag_ns, raw) in enumerate(reader.messages(connections=cons), start=1):
            if stop_ns is not None and bag_ns > stop_ns:
                break
            try:
                msg: Any = reader.deserialize(raw, con.msgtype)
                if con.topic == scans_t:
                    if max_frames is not None and len(scans) >= max_frames:
                        continue
                    scans.append(
                        _Scan(
                            number,
                            bag_ns,
                            _stamp(msg.header, bag_ns),
                            str(msg.header.frame_id).lstrip("/"),
                            float(msg.angle_min),
                            float(msg.angle_increment),
                            float(msg.range_min),
                            float(msg.range_max),
                            np.asarray(msg.ranges, dtype=np.float32),
                        )
                    )
                    if max_frames is not None and len(scans) == max_frames:
                        stop_ns = bag_ns + int(command_timeout * 1e9)
                elif con.topic == cmd_t:
                    if con.msgtype == JOY:
                        axes = list(msg.axes)
                        a, b = float(axes[joy_axes[0]]), float(axes[joy_axes[1]])
                        bag.commands.append((bag_ns, a, b, True))
                    else:
                        tw = msg.twist if con.msgtype == TWIST_STAMPED else msg
                        bag.commands.append(
                            (bag_ns, float(tw.linear.x), float(tw.angular.z), False)
                        )
                elif con.topic == odom_t:
                    t = _stamp(msg.header, bag_ns)
                    pose = msg.pose.pose
                    xy = (float(pose.position.x), float(pose.position.y))
                    bag.odom.add(t, *xy, _yaw(pose.orientation))
                    twist = msg.twist.twist
                    bag.odom_velocity.append((t, float(twist.linear.x), float(twist.angular.z)))
                    bag.odom_child = str(msg.child_frame_id).lstrip("/")
                elif con.msgtype == TF:
                    static = con.topic.endswith("tf_static")
                    for tr in msg.transforms:
                        t = -math.inf if static else _stamp(tr.header, bag_ns)
                        v = tr.transform.translation
                        tree.add(
                            str(tr.header.frame_id),
                            str(tr.child_frame_id),
                            t,
                            float(v.x),
                            float(v.y),
                            _yaw(tr.transform.rotation),
                        )
            except Exception as exc:  # a garbled message fails inside rosbags in many ways
                what = (
                    f"message {number} on {con.topic} cannot be read ({type(exc).__name__}: {exc})"
                )
                if not skip_bad:
                    raise RecordingError(root, number, what) from None
                bag.bad.append(f"{root}:{number}: {what}")
    except RecordingError:
        raise
    except Exception as exc:  # a damaged bag fails inside rosbags in many ways
        raise RecordingError(root, None, f"cannot read the bag: {exc}") from None
    finally:
        reader.close()
    if not scans:
        raise RecordingError(root, None, f"no message on {scans_t}")
    return _frames(bag, base_frame, fixed_frame, mount, use_tf, command_timeout, period)


def _frames(
    bag: _Bag,
    base_frame: str | None,
    fixed_frame: str | None,
    mount: tuple[float, float, float] | None,
    use_tf: bool,
    command_timeout: float,
    period: float | None,
) -> Recording:
    root, scans, tree, odom = bag.root, bag.scans, bag.tree, bag.odom
    laser_frame = scans[0].frame_id
    chain = tree.chain(laser_frame)
    if base_frame is None:
        base_frame = bag.odom_child or next(
            (f for f in ("base_footprint", "base_link") if f in chain), laser_frame
        )
    source: dict[str, str] = {}
    if mount is not None:
        the_mount = mount
        source["mount"] = "option"
    else:
        found = tree.lookup(base_frame, laser_frame, 0.0) if base_frame != laser_frame else None
        if found is None:
            the_mount = (0.0, 0.0, 0.0)
            source["mount"] = f"no TF from {base_frame} to {laser_frame}: 0"
        else:
            the_mount = found
            source["mount"] = f"TF {base_frame} -> {laser_frame}"
    pose_from = "none"
    if bag.odom_topic is not None and odom.t:
        pose_from = f"{bag.odom_topic} (Odometry)"
    elif tree.parent and (use_tf or bag.odom_topic is None):
        fixed = fixed_frame or chain[-1]
        if tree.lookup(fixed, laser_frame, 0.0) is not None and fixed != laser_frame:
            pose_from = f"TF {fixed} -> {laser_frame}"
        elif use_tf:
            raise RecordingError(root, None, f"TF has no chain from {fixed} to {laser_frame}")
    elif use_tf:
        raise RecordingError(root, None, "no TF in the bag")
    raw = np.array([s.stamp for s in scans])
    try:
        stamps, report = repair_stamps(raw, period=period)
    except ValueError as exc:
        raise RecordingError(root, None, str(exc)) from None
    poses = np.zeros((len(scans), 3))
    origins = np.zeros((len(scans), 3))
    inv = _inverse(the_mount)
    for i, s in enumerate(scans):
        if pose_from.endswith("(Odometry)"):
            base = odom.at(s.stamp)
            sensor = _compose(base, the_mount)
        elif pose_from.startswith("TF"):
            found = tree.lookup(fixed_frame or chain[-1], laser_frame, s.stamp)
            assert found is not None
            sensor = found
            base = _compose(sensor, inv)
        else:
            base = (0.0, 0.0, 0.0)
            sensor = the_mount
        poses[i] = (base[0], base[1], math.atan2(math.sin(base[2]), math.cos(base[2])))
        origins[i] = (sensor[0], sensor[1], math.atan2(math.sin(sensor[2]), math.cos(sensor[2])))
    users: list[tuple[float, float] | None] = [None] * len(scans)
    sticks: list[tuple[float, float] | None] = [None] * len(scans)
    cmd_t = bag.command_topic
    if cmd_t is not None and bag.commands:
        cmd_ns = np.array([c[0] for c in bag.commands], dtype=np.int64)
        for i, s in enumerate(scans):
            k = int(np.searchsorted(cmd_ns, s.bag_ns, side="right")) - 1
            if k < 0 or (s.bag_ns - cmd_ns[k]) * 1e-9 > command_timeout:
                continue
            _, a, b, joy = bag.commands[k]
            if joy:
                sticks[i] = (a, b)
            else:
                users[i] = (a, b)
        what = f"{cmd_t} ({bag.command_types[cmd_t].rsplit('/', 1)[-1]})"
    elif pose_from != "none":
        users = list(commands_from_poses(poses, stamps))
        what = "poses (the arc from each scan to the next)"
    else:
        raise RecordingError(
            root,
            None,
            "no command topic (Twist, TwistStamped, Joy) and no pose to recover them from",
        )
    velocities: list[tuple[float, float] | None] = [None] * len(scans)
    odom_vel = bag.odom_velocity
    if odom_vel and pose_from.endswith("(Odometry)"):
        vt = np.array([o[0] for o in odom_vel])
        for i, s in enumerate(scans):
            k = int(np.searchsorted(vt, s.stamp, side="right")) - 1
            if k >= 0:
                velocities[i] = (odom_vel[k][1], odom_vel[k][2])
    frames = []
    beams: dict[int, int] = {}
    for i, s in enumerate(scans):
        n = len(s.ranges)
        beams[n] = beams.get(n, 0) + 1
        scan = Scan.from_readings(
            s.ranges,
            origin=(float(origins[i, 0]), float(origins[i, 1]), float(origins[i, 2])),
            range_min=s.range_min,
            range_max=s.range_max,
            angle_min=s.angle_min,
            angle_increment=s.angle_increment,
        )
        frames.append(
            Frame(
                float(stamps[i]),
                scan,
                (float(poses[i, 0]), float(poses[i, 1]), float(poses[i, 2])),
                users[i],
                sticks[i],
                velocities[i],
                s.index,
                float(raw[i]),
            )
        )
    s0 = scans[0]
    laser: dict[str, Any] = {
        "message": f"{bag.scan_topic} (LaserScan)",
        "frame": laser_frame,
        "beams": beams,
        "fov_deg": math.degrees(s0.angle_increment * (len(s0.ranges) - 1)),
        "resolution_deg": math.degrees(s0.angle_increment),
        "first_angle_deg": math.degrees(s0.angle_min),
        "range_min": s0.range_min,
        "range_max": s0.range_max,
        "mount": list(the_mount),
        "source": source,
    }
    topics = {"scan": bag.scan_topic, "command": cmd_t, "pose": bag.odom_topic}
    meta = {"pose": pose_from, "base_frame": base_frame, "topics": topics}
    return Recording(str(root), bag.kind, frames, laser, report, what, bag.bad, {}, meta)
