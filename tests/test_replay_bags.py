"""ROS 1 and ROS 2 bags: part of a real log converted with rosbags' writer replays to the same
decisions as the log; topics are found or named; the filtered commands are written back."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags import rosbag1
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from test_replay_carmen import shared_log

from qpshare.apps.replay.carmen import read_carmen
from qpshare.apps.replay.output import write_replay
from qpshare.apps.replay.recording import Recording
from qpshare.apps.replay.rosbag import read_bag
from qpshare.apps.replay.rosbag_write import write_bag
from qpshare.apps.replay.run import ReplayResult, replay
from qpshare.errors import RecordingError

N = 120


@pytest.fixture(scope="module", params=["intel", "csail"])
def log(request: pytest.FixtureRequest) -> Recording:
    return read_carmen(shared_log(request.param), max_frames=N)


def same_decisions(a: ReplayResult, b: ReplayResult) -> None:
    assert len(a.table["scan"]) == len(b.table["scan"]) == N
    np.testing.assert_array_equal(a.table["mode"], b.table["mode"])
    np.testing.assert_array_equal(a.table["active"], b.table["active"])
    for col in ("v", "omega", "user_v", "user_omega"):  # float32 ranges in a LaserScan
        np.testing.assert_allclose(a.table[col], b.table[col], atol=1e-5)
    for col in ("x", "y", "stamp"):
        np.testing.assert_allclose(a.table[col], b.table[col], atol=1e-6)
    assert a.summary["material"] == b.summary["material"]
    assert a.summary["stopped"] == b.summary["stopped"]


def _ros1_bag_by_hand(rec: Recording, path: Path) -> None:
    """The recording as a ROS 1 bag written with rosbags directly: LaserScan, Twist, /tf."""
    ts = get_typestore(Stores.ROS1_NOETIC)
    ts.register(
        get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage")
    )
    T = ts.types
    seq = [0]

    def header(t: float, frame: str) -> Any:
        seq[0] += 1
        sec = math.floor(t)
        stamp = T["builtin_interfaces/msg/Time"](sec=sec, nanosec=int(round((t - sec) * 1e9)))
        return T["std_msgs/msg/Header"](seq=seq[0], stamp=stamp, frame_id=frame)

    def transform(t: float, parent: str, child: str, x: float, y: float, yaw: float) -> Any:
        v = T["geometry_msgs/msg/Vector3"](x=x, y=y, z=0.0)
        q = T["geometry_msgs/msg/Quaternion"](
            x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)
        )
        tr = T["geometry_msgs/msg/Transform"](translation=v, rotation=q)
        return T["geometry_msgs/msg/TransformStamped"](
            header=header(t, parent), child_frame_id=child, transform=tr
        )

    with rosbag1.Writer(path) as w:
        scan_c = w.add_connection("/base_scan", "sensor_msgs/msg/LaserScan", typestore=ts)
        cmd_c = w.add_connection("/cmd_vel", "geometry_msgs/msg/Twist", typestore=ts)
        tf_c = w.add_connection("/tf", "tf2_msgs/msg/TFMessage", typestore=ts)
        for f in rec.frames:
            t = f.stamp
            ns = int(round(t * 1e9))
            # the laser's pose in the world straight from the log: map -> laser
            x, y, yaw = f.scan.origin
            msg = T["tf2_msgs/msg/TFMessage"](transforms=[transform(t, "map", "laser", x, y, yaw)])
            w.write(tf_c, ns - 1000, ts.serialize_ros1(msg, "tf2_msgs/msg/TFMessage"))
            v3 = T["geometry_msgs/msg/Vector3"]
            assert f.user is not None
            twist = T["geometry_msgs/msg/Twist"](
                linear=v3(x=f.user[0], y=0.0, z=0.0), angular=v3(x=0.0, y=0.0, z=f.user[1])
            )
            w.write(cmd_c, ns - 1000, ts.serialize_ros1(twist, "geometry_msgs/msg/Twist"))
            a = f.scan.angles
            raw = np.where(np.isinf(f.scan.ranges), 81.91, f.scan.ranges)  # raw: no REP 117 yet
            scan = T["sensor_msgs/msg/LaserScan"](
                header=header(t, "laser"),
                angle_min=float(a[0]),
                angle_max=float(a[-1]),
                angle_increment=float(a[1] - a[0]),
                time_increment=0.0,
                scan_time=0.0,
                range_min=0.0,
                range_max=float(f.scan.range_max),
                ranges=raw.astype(np.float32),
                intensities=np.zeros(0, dtype=np.float32),
            )
            w.write(scan_c, ns, ts.serialize_ros1(scan, "sensor_msgs/msg/LaserScan"))


def test_ros1_bag_written_by_hand_replays_like_the_log(log: Recording, tmp_path: Path) -> None:
    path = tmp_path / "part.bag"
    _ros1_bag_by_hand(log, path)
    bag = read_bag(path)
    assert bag.kind == "ros1"
    assert bag.meta["pose"] == "TF map -> laser"
    assert bag.commands == "/cmd_vel (Twist)"
    assert np.isinf(bag.frames[0].scan.ranges).sum() == np.isinf(log.frames[0].scan.ranges).sum()
    same_decisions(replay(log, chair="pioneer"), replay(bag, chair="pioneer"))


@pytest.mark.parametrize(
    ("name", "options"),
    [
        ("ros2_sqlite3", {"storage": "sqlite3"}),
        ("ros2_mcap", {"storage": "mcap", "command": "twist_stamped", "pose": "tf"}),
        ("ros2_joy", {"command": "joy", "v_max": 0.8, "d": 0.1}),
        ("ros1.bag", {"pose": "odometry"}),
    ],
)
def test_converted_bag_replays_like_the_log(
    log: Recording, tmp_path: Path, name: str, options: dict[str, object]
) -> None:
    path = write_bag(log, tmp_path / name, **options)  # type: ignore[arg-type]
    bag = read_bag(path)
    assert bag.kind == ("ros1" if name.endswith(".bag") else "ros2")
    assert len(bag) == N
    for coordinator in ("qp", "paper"):
        a = replay(log, coordinator=coordinator, chair="pioneer")
        b = replay(bag, coordinator=coordinator, chair="pioneer")
        same_decisions(a, b)


def test_topics_are_found_or_named(log: Recording, tmp_path: Path) -> None:
    first = write_bag(log.head(10), tmp_path / "one")
    # a second LaserScan and a second command topic in another bag of the same folder layout
    from rosbags import rosbag2

    path = tmp_path / "two"
    ts = get_typestore(Stores.ROS2_HUMBLE)
    with AnyReader([first]) as r, rosbag2.Writer(path, version=9) as w:
        cons = {}
        for con, t, raw in r.messages():
            for topic in (
                {con.topic, con.topic + "_copy"}
                if con.topic in ("/scan", "/cmd_vel")
                else {con.topic}
            ):
                if topic not in cons:
                    cons[topic] = w.add_connection(topic, con.msgtype, typestore=ts)
                w.write(cons[topic], t, raw)
    with pytest.raises(RecordingError, match=r"2 LaserScan topics .*--scan-topic"):
        read_bag(path)
    with pytest.raises(RecordingError, match=r"2 command topics .*--command-topic"):
        read_bag(path, scan_topic="/scan")
    rec = read_bag(path, scan_topic="/scan_copy", command_topic="/cmd_vel")
    assert len(rec) == 10
    with pytest.raises(RecordingError, match="no LaserScan topic '/nope'"):
        read_bag(path, scan_topic="/nope")


def test_filtered_commands_are_written_back(log: Recording, tmp_path: Path) -> None:
    result = replay(log, chair="pioneer")
    for target in (tmp_path / "out.bag", tmp_path / "out_mcap"):
        write_replay(result, tmp_path / "run", figure=False, bag=target, bag_storage="mcap")
        with AnyReader([target]) as r:
            got: dict[str, list[tuple[float, float]]] = {}
            for con, _, raw in r.messages():
                msg: Any = r.deserialize(raw, con.msgtype)
                got.setdefault(con.topic, []).append((msg.twist.linear.x, msg.twist.angular.z))
        np.testing.assert_allclose(np.array(got["/qpshare/cmd_vel"])[:, 0], result.table["v"])
        np.testing.assert_allclose(np.array(got["/qpshare/cmd_vel"])[:, 1], result.table["omega"])
        np.testing.assert_allclose(
            np.array(got["/qpshare/cmd_vel_user"])[:, 0], result.table["user_v"]
        )
    with pytest.raises(RecordingError, match="exists already"):
        write_replay(result, tmp_path / "run", figure=False, bag=tmp_path / "out.bag")


def test_a_damaged_bag_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "broken.bag"
    path.write_bytes(b"#ROSBAG V2.0\n" + b"\x00" * 100)
    with pytest.raises(RecordingError, match=r"broken\.bag"):
        read_bag(path)
    with pytest.raises(RecordingError, match="not a ROS bag"):
        read_bag(tmp_path)


def test_a_garbled_message_names_bag_and_message(log: Recording, tmp_path: Path) -> None:
    from rosbags import rosbag2

    good = write_bag(log.head(12), tmp_path / "good")
    path = tmp_path / "garbled"
    ts = get_typestore(Stores.ROS2_HUMBLE)
    scans = 0
    with AnyReader([good]) as r, rosbag2.Writer(path, version=9) as w:
        cons = {}
        for con, t, raw in r.messages():
            if con.topic not in cons:
                cons[con.topic] = w.add_connection(con.topic, con.msgtype, typestore=ts)
            if con.topic == "/scan":
                scans += 1
                if scans == 5:
                    raw = raw[:40]  # cut short
            w.write(cons[con.topic], t, raw)
    with pytest.raises(RecordingError, match=r"message \d+ on /scan cannot be read") as info:
        read_bag(path)
    assert info.value.line is not None
    rec = read_bag(path, skip_bad=True)
    assert len(rec) == 11
    assert len(rec.bad) == 1 and "/scan" in rec.bad[0]
