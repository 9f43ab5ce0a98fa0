"""Property-based tests of bag reading (ess.ros.bag.bag_topics / read_bag): rosbag2 folders
(MCAP and sqlite3) with a damaged storage file, metadata.yaml or message payloads give their
messages or one clean InputError naming the bag; the command line says it in one line."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
import yaml

pytest.importorskip("rclpy")
# rclpy's type support imports lark-parser, which imports the deprecated sre_parse.
pytestmark = pytest.mark.filterwarnings("ignore:module 'sre_:DeprecationWarning")

from ess.config import config_to_dict, load_config  # noqa: E402
from ess.ros.bag import BagRecorder, bag_topics, read_bag  # noqa: E402
from fuzzing import (  # noqa: E402
    any_input,
    check_cli_error,
    check_input_error,
    corrupt_bytes,
    corrupt_document,
    fuzz_settings,
    run_main,
    time_limit,
)
from hypothesis import given  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from sensor_msgs.msg import PointCloud2, PointField  # noqa: E402
from std_msgs.msg import String  # noqa: E402

TOPICS = {"/cloud": "sensor_msgs/msg/PointCloud2", "/odom": "nav_msgs/msg/Odometry",
          "/note": "std_msgs/msg/String"}
EXT = {"mcap": ".mcap", "sqlite3": ".db3"}
T0 = 1_700_000_000_000_000_000


def cloud(ns: int, points: int = 40) -> PointCloud2:
    msg = PointCloud2(height=1, width=points, point_step=16, row_step=16 * points,
                      is_bigendian=False, is_dense=True)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 10**9)
    msg.header.frame_id = "lidar"
    msg.fields = [PointField(name=n, offset=4 * i, datatype=PointField.FLOAT32, count=1)
                  for i, n in enumerate("xyz")]
    msg.data = np.random.default_rng(ns % 1000).uniform(-5, 5, (points, 4)).astype(
        np.float32).tobytes()
    return msg


def odometry(ns: int, x: float) -> Odometry:
    msg = Odometry()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 10**9)
    msg.header.frame_id, msg.child_frame_id = "map", "base_link"
    msg.pose.pose.position.x, msg.pose.pose.orientation.w = x, 1.0
    return msg


def messages() -> list[tuple[str, int, bytes]]:
    sent = [("/note", T0, serialize_message(String(data="first ✓")))]
    for i in range(4):
        sent.append(("/cloud", T0 + i * 10**8, serialize_message(cloud(T0 + i * 10**8))))
        sent.append(("/odom", T0 + i * 10**8 + 1, serialize_message(odometry(T0, i * 0.5))))
    return sent


def record(path, storage: str, sent) -> None:
    with BagRecorder(path, storage) as rec:
        for topic, msgtype in TOPICS.items():
            rec.add_topic(topic, msgtype)
        for topic, ns, raw in sent:
            rec.write(topic, ns, raw)


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    """One good bag per storage, recorded once; each example damages a fresh copy."""
    folder = tmp_path_factory.mktemp("fuzz_bag")
    for storage in EXT:
        record(folder / f"good_{storage}", storage, messages())
    return folder


def fresh(bags, storage: str):
    path = bags / "run"
    if path.exists():
        shutil.rmtree(path)
    shutil.copytree(bags / f"good_{storage}", path)
    return path, path / ("good_" + storage + EXT[storage])


def check_reads(path) -> None:
    """bag_topics and read_bag: results, or InputError naming the bag; never a hang."""
    with time_limit(20):
        try:
            topics = bag_topics(path)
            assert isinstance(topics, dict)
            wanted = {t: m for t, m in TOPICS.items() if topics.get(t, (None,))[0] == m}
            for m in read_bag(path, wanted):
                assert m.topic in wanted and isinstance(m.stamp_ns, int)
        except Exception as err:  # noqa: BLE001 - the property is about every exception
            check_input_error(err, path)


def test_the_seeds_are_valid(bags):
    for storage in EXT:
        path, _ = fresh(bags, storage)
        assert bag_topics(path) == {"/cloud": (TOPICS["/cloud"], 4),
                                    "/odom": (TOPICS["/odom"], 4), "/note": (TOPICS["/note"], 1)}
        assert len(list(read_bag(path, TOPICS))) == 9


@fuzz_settings(60)
@given(storage=st.sampled_from(sorted(EXT)), data=st.data())
def test_corrupt_storage_file(bags, storage, data):
    """Flipped, cut, deleted and inserted bytes in the .mcap / .db3, or random bytes."""
    path, file = fresh(bags, storage)
    file.write_bytes(data.draw(st.one_of(corrupt_bytes(file.read_bytes()),
                                         st.binary(max_size=512))))
    check_reads(path)


@fuzz_settings(40)
@given(storage=st.sampled_from(sorted(EXT)), data=st.data())
def test_corrupt_metadata(bags, storage, data):
    path, _ = fresh(bags, storage)
    meta = path / "metadata.yaml"
    text = meta.read_text()
    new = data.draw(st.one_of(
        any_input(text.encode(), sep=":"),
        corrupt_document(yaml.safe_load(text), keys=("version", "relative_file_paths", "topic"))
        .map(lambda d: yaml.safe_dump(d).encode())))
    meta.write_bytes(new)
    check_reads(path)


@fuzz_settings(25)
@given(storage=st.sampled_from(sorted(EXT)), data=st.data())
def test_corrupt_message_payloads(bags, storage, data):
    """Recorded bytes that are no valid CDR of their type (cut, flipped, random)."""
    sent = messages()
    i = data.draw(st.integers(0, len(sent) - 1))
    topic, ns, raw = sent[i]
    bad = data.draw(corrupt_bytes(raw[4:]))
    sent[i] = (topic, ns, raw[:4] + bad)
    path = bags / "payload"
    if path.exists():
        shutil.rmtree(path)
    record(path, storage, sent)
    check_reads(path)


def _replay_bag(path, cloud_msg: PointCloud2 | None = None) -> None:
    """A bag `ess replay` reads: the journal's setup line, poses and one cloud."""
    config = load_config(overrides={"ros.pose_type": "odometry"})
    setup = {"event": "setup", "config": config_to_dict(config), "seed": 0,
             "resolution": 0.1, "floor_z": 0.0, "start": [0.0, 0.0]}
    ros = config.ros
    with BagRecorder(path, "mcap") as rec:
        rec.add_topic(ros.events_topic, "std_msgs/msg/String")
        rec.add_topic(ros.lidar_topic, "sensor_msgs/msg/PointCloud2")
        rec.add_topic(ros.pose_topic, "nav_msgs/msg/Odometry")
        rec.write(ros.events_topic, T0, serialize_message(String(data=json.dumps(setup))))
        for k in range(3):
            rec.write(ros.pose_topic, T0 + k * 10**8, serialize_message(
                odometry(T0 + k * 10**8, 0.1 * k)))
        rec.write(ros.lidar_topic, T0 + 10**8, serialize_message(cloud_msg or cloud(T0 + 10**8)))


def test_cli_reports_a_corrupt_bag_and_cloud_in_one_line(tmp_path, capsys):
    """`ess replay`: a cut storage file, and a cloud whose point_step does not hold its
    fields, each end in exit status 2 and one line naming the bag, no traceback."""
    cut = tmp_path / "cut"
    _replay_bag(cut)
    file = cut / "cut.mcap"
    file.write_bytes(file.read_bytes()[: file.stat().st_size * 2 // 3])
    broken = cloud(T0 + 10**8)
    broken.point_step = 10  # z at offset 8 needs 12 bytes
    bad_cloud = tmp_path / "bad_cloud"
    _replay_bag(bad_cloud, broken)
    for bag, words in ((cut, "bag"), (bad_cloud, "point_step 10")):
        result = run_main(capsys, "replay", bag, "-o", tmp_path / f"out_{bag.name}")
        check_cli_error(result, bag)
        assert words in result.stderr
        assert not (tmp_path / f"out_{bag.name}").exists()
