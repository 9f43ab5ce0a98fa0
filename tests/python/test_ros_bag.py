"""ess.ros.bag: rclpy-serialized messages through BagRecorder and back through read_bag."""

import threading

import numpy as np
import pytest

pytest.importorskip("rclpy")
# rclpy's type support imports the old lark-parser, which warns on import.
pytestmark = pytest.mark.filterwarnings("ignore:module 'sre_:DeprecationWarning")

from ess.errors import InputError  # noqa: E402
from ess.ros.bag import BagRecorder, bag_topics, read_bag  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from rosbags.rosbag2 import Reader  # noqa: E402
from sensor_msgs.msg import Joy, PointCloud2, PointField  # noqa: E402
from std_msgs.msg import String  # noqa: E402

STORAGES = ["mcap", "sqlite3"]
EXT = {"mcap": ".mcap", "sqlite3": ".db3"}
TOPICS = {
    "/cloud": "sensor_msgs/msg/PointCloud2",
    "/odom": "nav_msgs/msg/Odometry",
    "/joy": "sensor_msgs/msg/Joy",
    "/note": "std_msgs/msg/String",
}
T0 = 1_700_000_000_000_000_000  # log times near today's, in ns


def stamp(msg, ns):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 10**9)
    return msg


def cloud(ns, points=3000, seed=0):
    """A PointXYZ-layout cloud (16 B per point) of random bytes."""
    msg = stamp(PointCloud2(), ns)
    msg.header.frame_id = "lidar"
    msg.height, msg.width = 1, points
    msg.fields = [
        PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1)
        for i, n in enumerate("xyz")
    ]
    msg.is_bigendian, msg.point_step, msg.row_step, msg.is_dense = False, 16, 16 * points, True
    msg.data = np.random.default_rng(seed).integers(0, 256, 16 * points, np.uint8).tobytes()
    return msg


def odometry(ns, i):
    msg = stamp(Odometry(), ns)
    msg.header.frame_id, msg.child_frame_id = "odom", "base_link"
    p = msg.pose.pose
    p.position.x, p.position.y, p.position.z = 1.5 + i, -2.25, 0.0
    p.orientation.z, p.orientation.w = 0.6, 0.8
    msg.pose.covariance = [0.01 * k for k in range(36)]
    msg.twist.twist.linear.x, msg.twist.twist.angular.z = 0.5, -0.125
    msg.twist.covariance = [float(k) for k in range(36)]
    return msg


def joy(ns, i):
    msg = stamp(Joy(), ns)
    msg.header.frame_id = "pad"
    msg.axes, msg.buttons = [0.5, -1.0, 0.25 * i], [1, 0, i]
    return msg


def note(text):
    msg = String()
    msg.data = text
    return msg


def record(path, storage, sent):
    """Records `sent` (topic, log time, rclpy message); returns the recorder and the CDR."""
    raws = [serialize_message(msg) for _, _, msg in sent]
    with BagRecorder(path, storage) as rec:
        for topic, msgtype in TOPICS.items():
            rec.add_topic(topic, msgtype)
        for (topic, ns, _), raw in zip(sent, raws):
            rec.write(topic, ns, raw)
        assert not path.exists()  # renamed into place only by close
    return rec, raws


def stored(path):
    """(topic, log time, CDR bytes) as the bag holds them, read by rosbags directly."""
    with Reader(path) as reader:
        return [(c.topic, ns, bytes(raw)) for c, ns, raw in reader.messages()]


def sent_messages():
    """Messages written out of log-time order, topic by topic, plus two at one log time."""
    ms = 10**6
    sent = [("/cloud", T0 + i * 100 * ms, cloud(T0 + i * 100 * ms, seed=i)) for i in range(5)]
    sent += [("/odom", T0 + (i * 100 + 10) * ms, odometry(T0 + i * 100 * ms, i)) for i in range(5)]
    sent += [("/joy", T0 + (i * 100 + 20) * ms, joy(T0 + i * 100 * ms, i)) for i in range(5)]
    sent += [("/note", T0 + 250 * ms, note("first")), ("/note", T0 + 250 * ms, note("zweite ✓"))]
    return sent


@pytest.mark.parametrize("storage", STORAGES)
def test_round_trip(tmp_path, storage):
    path = tmp_path / "run"
    sent = sent_messages()
    rec, raws = record(path, storage, sent)

    assert rec.messages == {"/cloud": 5, "/odom": 5, "/joy": 5, "/note": 2}
    assert sorted(p.name for p in path.iterdir()) == ["metadata.yaml", "run" + EXT[storage]]
    assert [p.name for p in tmp_path.iterdir()] == ["run"]  # no temporary folder left
    assert bag_topics(path) == {
        "/cloud": (TOPICS["/cloud"], 5),
        "/odom": (TOPICS["/odom"], 5),
        "/joy": (TOPICS["/joy"], 5),
        "/note": (TOPICS["/note"], 2),
    }

    # Stable sort: equal log times keep their write order.
    order = sorted(range(len(sent)), key=lambda k: sent[k][1])
    # Byte-exact storage. (Re-serializing is not: rclpy leaves CDR padding uninitialized.)
    assert stored(path) == [(sent[k][0], sent[k][1], raws[k]) for k in order]
    got = list(read_bag(path, TOPICS))
    assert [(m.topic, m.stamp_ns) for m in got] == [sent[k][:2] for k in order]
    for m, k in zip(got, order):
        topic, _, sent_msg = sent[k]
        assert m.msgtype == TOPICS[topic]
        CHECKS[topic](m.msg, sent_msg)


def check_cloud(got, sent):
    assert (got.header.stamp.sec, got.header.stamp.nanosec) == (
        sent.header.stamp.sec,
        sent.header.stamp.nanosec,
    )
    assert got.header.frame_id == "lidar"
    assert (got.height, got.width, got.point_step, got.row_step) == (1, 3000, 16, 48000)
    assert [(f.name, f.offset, f.datatype, f.count) for f in got.fields] == [
        ("x", 0, 7, 1),
        ("y", 4, 7, 1),
        ("z", 8, 7, 1),
    ]
    assert (got.is_bigendian, got.is_dense) == (False, True)
    assert got.data.tobytes() == bytes(sent.data)


def check_odometry(got, sent):
    assert got.header.stamp.sec == sent.header.stamp.sec
    assert (got.header.frame_id, got.child_frame_id) == ("odom", "base_link")
    p = got.pose.pose
    assert (p.position.x, p.position.y, p.position.z) == (
        sent.pose.pose.position.x,
        -2.25,
        0.0,
    )
    assert (p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w) == (
        0.0,
        0.0,
        0.6,
        0.8,
    )
    assert got.pose.covariance.tolist() == list(sent.pose.covariance)
    assert got.twist.covariance.tolist() == list(sent.twist.covariance)
    assert (got.twist.twist.linear.x, got.twist.twist.angular.z) == (0.5, -0.125)


def check_joy(got, sent):
    assert got.header.frame_id == "pad"
    assert got.axes.tolist() == list(sent.axes)
    assert got.buttons.tolist() == list(sent.buttons)


def check_note(got, sent):
    assert got.data == sent.data


CHECKS = {"/cloud": check_cloud, "/odom": check_odometry, "/joy": check_joy, "/note": check_note}


def test_read_only_requested_topics(tmp_path):
    path = tmp_path / "run"
    record(path, "mcap", sent_messages())
    got = list(read_bag(path, {"/joy": TOPICS["/joy"]}))
    assert [m.topic for m in got] == ["/joy"] * 5
    assert list(read_bag(path, {})) == []


@pytest.mark.parametrize("storage", STORAGES)
def test_write_from_threads(tmp_path, storage):
    """ROS executor threads call write concurrently (sqlite3 would refuse a foreign thread)."""
    path = tmp_path / "run"
    with BagRecorder(path, storage) as rec:
        rec.add_topic("/note", TOPICS["/note"])

        def writer(k):
            for i in range(50):
                rec.write("/note", T0 + 1000 * i + k, serialize_message(note(f"{k}:{i}")))

        threads = [threading.Thread(target=writer, args=(k,)) for k in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    assert rec.messages == {"/note": 200}
    texts = [m.msg.data for m in read_bag(path, {"/note": TOPICS["/note"]})]
    assert sorted(texts) == sorted(f"{k}:{i}" for k in range(4) for i in range(50))


def test_exception_inside_with_discards_the_recording(tmp_path):
    """Chosen behaviour: the temporary folder is removed, nothing appears at `path`."""
    path = tmp_path / "run"
    with pytest.raises(RuntimeError, match="boom"), BagRecorder(path) as rec:
        rec.add_topic("/note", TOPICS["/note"])
        rec.write("/note", T0, serialize_message(note("lost")))
        assert [p.name for p in tmp_path.iterdir()][0].startswith(".run.")
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []
    rec.close()  # does nothing after the abort
    assert list(tmp_path.iterdir()) == []


def test_existing_path_refused(tmp_path):
    path = tmp_path / "run"
    path.mkdir()
    with pytest.raises(InputError, match="exists already") as err:
        BagRecorder(path)
    assert str(path) in str(err.value)
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def test_recorder_input_errors(tmp_path):
    path = tmp_path / "run"
    with pytest.raises(InputError, match="storage"):
        BagRecorder(path, "rosbag1")
    with BagRecorder(path) as rec:
        rec.add_topic("/note", TOPICS["/note"])
        rec.add_topic("/note", TOPICS["/note"])  # again: no-op
        with pytest.raises(InputError, match="/note.*recorded as std_msgs/msg/String"):
            rec.add_topic("/note", "sensor_msgs/msg/Joy")
        with pytest.raises(InputError, match="/x.*unknown"):
            rec.add_topic("/x", "my_msgs/msg/Custom")
        with pytest.raises(InputError, match="/joy.*add_topic"):
            rec.write("/joy", T0, serialize_message(joy(T0, 0)))
        with pytest.raises(InputError, match="CDR"):
            rec.write("/note", T0, b"hello")
        with pytest.raises(InputError, match="stamp_ns"):
            rec.write("/note", 1.5, serialize_message(note("x")))
        rec.write("/note", T0, serialize_message(note("kept")))
    assert bag_topics(path) == {"/note": (TOPICS["/note"], 1)}
    with pytest.raises(InputError, match="closed"):
        rec.write("/note", T0, serialize_message(note("late")))


def test_missing_topic_named(tmp_path):
    path = tmp_path / "run"
    record(path, "mcap", sent_messages())
    with pytest.raises(InputError) as err:
        read_bag(path, {"/scan": "sensor_msgs/msg/LaserScan"})  # raises before iterating
    text = str(err.value)
    assert str(path) in text and "/scan" in text
    assert "/cloud (sensor_msgs/msg/PointCloud2)" in text and "/note (std_msgs/msg/String)" in text


def test_wrong_msgtype(tmp_path):
    path = tmp_path / "run"
    record(path, "sqlite3", sent_messages())
    with pytest.raises(InputError, match="/odom.*nav_msgs/msg/Odometry, expected geometry_msgs"):
        read_bag(path, {"/cloud": TOPICS["/cloud"], "/odom": "geometry_msgs/msg/PoseStamped"})


@pytest.mark.parametrize("storage", STORAGES)
def test_truncated_message(tmp_path, storage):
    path = tmp_path / "run"
    good = serialize_message(cloud(T0))
    with BagRecorder(path, storage) as rec:
        rec.add_topic("/cloud", TOPICS["/cloud"])
        rec.write("/cloud", T0, good)
        rec.write("/cloud", T0 + 100, good[: len(good) // 2])
    messages = read_bag(path, {"/cloud": TOPICS["/cloud"]})
    assert next(messages).msg.width == 3000
    with pytest.raises(InputError) as err:
        next(messages)
    text = str(err.value)
    assert str(path) in text and "'/cloud'" in text
    assert f"message 1 (log time {T0 + 100} ns)" in text


@pytest.mark.parametrize("storage", STORAGES)
def test_truncated_storage_file(tmp_path, storage):
    path = tmp_path / "run"
    record(path, storage, sent_messages())
    file = path / ("run" + EXT[storage])
    file.write_bytes(file.read_bytes()[: file.stat().st_size // 2])
    with pytest.raises(InputError, match="cannot read the bag") as err:
        read_bag(path, TOPICS)
    assert str(path) in str(err.value)
    with pytest.raises(InputError):
        bag_topics(path)


def test_corrupt_sqlite3_pages(tmp_path):
    """Each damaged page of the .db3 ends in a clean read or an InputError, never in an
    apsw/sqlite error; some of them are found only while iterating."""
    path = tmp_path / "run"
    record(path, "sqlite3", sent_messages())
    file = path / "run.db3"
    data = file.read_bytes()
    page = int.from_bytes(data[16:18], "big")  # sqlite's header: the page size
    found_late = 0
    for start in range(page, len(data), page):
        file.write_bytes(data[:start] + b"\xff" * 8 + data[start + 8 :])
        try:
            messages = read_bag(path, TOPICS)
        except InputError:
            continue
        try:
            list(messages)
        except InputError as err:
            assert str(path) in str(err)
            found_late += 1
    assert found_late


def test_not_a_bag(tmp_path):
    with pytest.raises(InputError, match="no such rosbag2 folder"):
        read_bag(tmp_path / "absent", TOPICS)
    (tmp_path / "notes.txt").write_text("hi")
    with pytest.raises(InputError, match="not a rosbag2 folder"):
        read_bag(tmp_path, TOPICS)
    with pytest.raises(InputError, match="not a rosbag2 folder"):
        bag_topics(tmp_path / "notes.txt")
